# Real master on Dynamixel (Protocol 2.0): one U2D2 per hand, 8 XL330-M077-T spools + 5 XC330-M181-T gimbal.
# Units: currents A, lengths m, angles rad, times ms. Loaded by cdpr_gym.master.dynamixel.DynamixelConfig.
baudrate: 4000000          # bus baud (motors must be commissioned to Baud Rate 6 = 4 Mbps)
latency_timer_ms: 1        # USB latency term in the SDK packet timeout (set the FTDI latency_timer to 1 too)
fast_sync_read: auto       # auto: probe at start-up, fall back to sync read | true | false
retries: 1                 # extra read attempts within one cycle budget
cycle_budget_ms: 10.0      # time a cycle may spend on retries (one timed-out read is ~5 ms)
max_failures: 10           # consecutive failed reads -> safe state and a fault naming the missing motor
safe_state: pretension     # pretension (cables taut at `pretension` N) | zero (all currents 0)
pretension: 1.0            # N per cable in the safe state and at start-up
host_watchdog_ms: 50       # no write() for this long -> safe state until the loop resumes
bus_watchdog: 5            # spool Bus Watchdog, x 20 ms (0 = off): motors stop if the host goes silent
status_every: 100          # cycles between Hardware Error Status / Bus Watchdog reads
calibration: null          # calibration YAML from `cdpr calibrate` (gimbal offsets, l0)
loop_rate_hz: 500          # the master loop's fixed rate on its own thread (cdpr_gym.teleop.loop), Hz
loop_max_misses: 25        # missed loop deadlines in a row -> safe state and a MasterLoopFault
loop_mode: process         # process: the loop in its own process with shared memory (no GIL shared with the
                           # renderer / encoder; measured faster in HIL and recording) | thread: on a thread
loop_nice: 0               # added to the loop process's niceness (e.g. -10 with root / CAP_SYS_NICE)
hands:
  left:
    port: /dev/serial/by-id/usb-FTDI_USB__-__Serial_Converter_CDPR_LEFT-if00-port0
    geometry: left         # CdprGeometry.default(side) or a geometry YAML path
    spools:
      ids: [1, 2, 3, 4, 5, 6, 7, 8]
      directions: [1, 1, 1, 1, -1, -1, -1, -1]   # +1: positive motor rotation pays cable out
      spool_radius: 0.0085   # m; spool values default to (and must match) the geometry's
      torque_constant: 0.146
      current_limit: 1.47  # A, <= the geometry's current_limit and 1.75 (XL330-M077 max)
    gimbal:
      mode: current        # start-up mode: current (backdrivable) | position (current-based position, mode 5)
      position_current: 0.4  # A, current bound in position mode
      joints:
        roll: {id: 9, sign: 1, offset: 0.0, current_limit: 0.6}
        pitch: {id: 10, sign: 1, offset: 0.0, current_limit: 0.6}
        yaw: {id: 11, sign: 1, offset: 0.0, current_limit: 0.6}
        trigger: {id: 12, sign: 1, offset: 0.0, current_limit: 0.4}
        rotation: {id: 13, sign: 1, offset: 0.0, current_limit: 0.6}
    pedal:                 # button -> {joint, above (rad)}, or null when it comes from cdpr_gym.inputs
      clutch: null
      keep: null
      rerecord: null
      stop: null
  right:
    port: /dev/serial/by-id/usb-FTDI_USB__-__Serial_Converter_CDPR_RIGHT-if00-port0
    geometry: right
    spools:
      ids: [1, 2, 3, 4, 5, 6, 7, 8]
      directions: [1, 1, 1, 1, -1, -1, -1, -1]
      spool_radius: 0.0085   # m; spool values default to (and must match) the geometry's
      torque_constant: 0.146
      current_limit: 1.47
    gimbal:
      mode: current
      position_current: 0.4
      joints:
        roll: {id: 9, sign: 1, offset: 0.0, current_limit: 0.6}
        pitch: {id: 10, sign: 1, offset: 0.0, current_limit: 0.6}
        yaw: {id: 11, sign: 1, offset: 0.0, current_limit: 0.6}
        trigger: {id: 12, sign: 1, offset: 0.0, current_limit: 0.4}
        rotation: {id: 13, sign: 1, offset: 0.0, current_limit: 0.6}
    pedal:
      clutch: null
      keep: null
      rerecord: null
      stop: null

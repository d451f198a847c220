# Emulated Dynamixel bus for one hand (`cdpr hw emulate --config cdpr_gym/config/dynamixel_emulator.yaml`).
# Run one emulator per hand; each prints its pty path on the first line (use it as the hand's `port`).
motors:
- {id: 1, model: XL330-M077}
- {id: 2, model: XL330-M077}
- {id: 3, model: XL330-M077}
- {id: 4, model: XL330-M077}
- {id: 5, model: XL330-M077}
- {id: 6, model: XL330-M077}
- {id: 7, model: XL330-M077}
- {id: 8, model: XL330-M077}
- {id: 9, model: XC330-M181}
- {id: 10, model: XC330-M181}
- {id: 11, model: XC330-M181}
- {id: 12, model: XC330-M181}
- {id: 13, model: XC330-M181}
fast_sync_read: true       # false: the firmware ignores FAST_SYNC_READ (the driver falls back to sync read)
physics_dt: 0.001          # s, plant step while idle
seed: 0                    # fault-injection RNG
faults:
  drop_rate: 0.0           # fraction of instruction packets lost on the wire (no effect, no reply)
  corrupt_rate: 0.0        # fraction of replies with a damaged CRC
  latency_ms: 0.0          # added before every reply
  missing: []              # ids that never answer
  hardware_error: {}       # id: Hardware Error Status bits (0x20 overload, 0x04 overheating, ...)

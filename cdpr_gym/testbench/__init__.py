"""What stands in for the hardware (used by benchmarks, commands and tests only): the motors' physics (motor), a
motor's control table (control_table), the Protocol 2.0 bus emulator on a pty (emulator), and hardware-in-the-loop:
the emulated buses bound to the simulated master's physics (hil_physics, rig, rig_process, hil_bench)."""

"""The master devices behind one protocol (cdpr_gym.master.device): the simulated master (sim/: MuJoCo CDPR
model, device, virtual operator hand) and the real one (dynamixel/: Protocol 2.0 / X330 codec, config, port,
hand, master, calibration procedure)."""

"""Master devices (simulated MuJoCo CDPR, real Dynamixel) behind one protocol."""

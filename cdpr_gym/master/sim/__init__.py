"""The simulated master: the MuJoCo model of both CDPRs with their gimbals (model), the device with encoders and
error sources (device.SimMaster), and the virtual operator hand on each handle (hand.VirtualHand)."""

"""The real master: two Dynamixel buses (XL330-M077 spools + XC330-M181 gimbal per hand) over dynamixel-sdk.
protocol: the Protocol 2.0 / X330 codec (control table, units, state block), shared with the emulator;
config: the driver YAML; port: the serial port; hand: one hand's bus; master: both hands as a MasterDevice;
calibrate: the calibration procedure."""

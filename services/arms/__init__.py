"""Real arms for the robot service: a Dynamixel (OpenManipulator-X pair) backend behind the
control loop's arm-pair seam, its bring-up commands (``bivla arms``) and a Protocol 2.0 bus
emulator on a pseudo-terminal. See docs/hardware.md."""

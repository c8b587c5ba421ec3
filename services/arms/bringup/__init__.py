"""Bring-up of the real arms (``bivla arms``): check, calibrate, the bus rate and the command."""

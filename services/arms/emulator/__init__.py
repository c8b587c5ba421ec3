"""Dynamixel arms without hardware: emulated X-series motors on a Protocol 2.0 bus on a
pseudo-terminal (tests, ``bivla arms emulate``)."""

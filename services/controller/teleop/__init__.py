"""Teleoperation tooling: the scripted operator, quality figures, scripted episodes, the loop
bench and ``bivla teleop``."""

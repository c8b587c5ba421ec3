"""Programs that drive a running robot service over Zenoh: ``bivla run``, ``bivla bench robot``."""

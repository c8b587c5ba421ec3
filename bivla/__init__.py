"""bivla core: the contracts every service shares.

Key expressions (:mod:`bivla.keys`), message types (:mod:`bivla.messages`), their msgpack codec
(:mod:`bivla.codec`), joint naming (:mod:`bivla.joints`) and Zenoh session helpers
(:mod:`bivla.bus`). Nothing in here imports a service.
"""

__version__ = "0.1.0"

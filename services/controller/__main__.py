"""``python -m services.controller``: the robot service, with ``bivla robot``'s flags and
``--log-level`` (default INFO)."""

from __future__ import annotations

import sys

from bivla.cli.standalone import run_main
from services.controller.robot import cli

DESCRIPTION = "The robot service: simulator + 1 kHz bilateral controller on the Zenoh network."

if __name__ == "__main__":
    sys.exit(
        run_main("python -m services.controller", "robot", DESCRIPTION, cli.add_arguments, cli.run)
    )

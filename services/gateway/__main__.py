"""``python -m services.gateway``: run the gateway (same flags as ``bivla gateway``, plus
``--log-level``, default INFO)."""

from __future__ import annotations

import sys

from bivla.cli.standalone import run_main
from services.gateway import cli

if __name__ == "__main__":
    sys.exit(
        run_main(
            "python -m services.gateway", "gateway", cli.DESCRIPTION, cli.add_arguments, cli.run
        )
    )

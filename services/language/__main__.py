"""``python -m services.language``: run the language service (same flags as ``bivla language
serve``, plus ``--log-level``, default WARNING)."""

from __future__ import annotations

import sys

from bivla.cli.standalone import run_main
from services.language import cli

if __name__ == "__main__":
    sys.exit(
        run_main(
            "python -m services.language",
            "language",
            cli.SERVE_DESCRIPTION,
            cli.build_serve_parser,
            cli.serve_command,
            log_level="WARNING",
        )
    )

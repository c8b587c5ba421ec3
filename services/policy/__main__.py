"""``python -m services.policy``: the policy server, with ``bivla policy serve``'s flags and
``--log-level`` (default INFO)."""

from __future__ import annotations

import sys

from bivla.cli.standalone import run_main
from services.policy import serve_cli

DESCRIPTION = "Policy server: answers bivla/policy/chunk."

if __name__ == "__main__":
    sys.exit(
        run_main(
            "python -m services.policy",
            "policy",
            DESCRIPTION,
            serve_cli.add_arguments,
            serve_cli.run_serve,
        )
    )

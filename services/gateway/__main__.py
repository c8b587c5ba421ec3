"""``python -m services.gateway``: run the gateway (same as ``bivla gateway``)."""

from __future__ import annotations

import sys

from services.gateway.cli import main

if __name__ == "__main__":
    sys.exit(main())

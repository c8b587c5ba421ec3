"""``python -m services.language``: run the language service (same as ``bivla language serve``)."""

from __future__ import annotations

import sys

from services.language.cli import main

if __name__ == "__main__":
    sys.exit(main())

import sys

from bivla.errors import BivlaError
from services.policy.serve_cli import main

try:
    sys.exit(main())
except BivlaError as exc:
    print(f"policy: error: {exc}", file=sys.stderr)
    sys.exit(2)

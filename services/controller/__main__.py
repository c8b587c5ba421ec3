import sys

from bivla.errors import BivlaError
from services.controller.robot.cli import main

try:
    sys.exit(main())
except BivlaError as exc:
    print(f"robot: error: {exc}", file=sys.stderr)
    sys.exit(2)

import sys

from services.recorder.main import main

sys.exit(main())

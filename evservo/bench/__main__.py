"""``python -m evservo.bench``: the core's benchmarks (``evservo bench`` adds the app's publishing probe)."""

import sys

from . import main

sys.exit(main())

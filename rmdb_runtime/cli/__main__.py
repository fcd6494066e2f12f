"""`python -m rmdb_runtime.cli ...`: the same as the `rmdb` console script."""

import sys

from . import main

sys.exit(main())

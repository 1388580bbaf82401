"""`python -m hapjax`: the command line."""

import sys

from hapjax.io.cli import main

sys.exit(main())

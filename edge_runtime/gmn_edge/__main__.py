"""``python -m gmn_edge`` = ``gmn-edge``."""

import sys

from gmn_edge.cli import main

sys.exit(main())

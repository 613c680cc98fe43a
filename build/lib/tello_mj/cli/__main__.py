"""`python -m tello_mj.cli ...` runs the command line."""

import sys

from tello_mj.cli import main

sys.exit(main())

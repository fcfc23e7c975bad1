"""``python -m motionfusion.cli``."""
import sys

from . import main

sys.exit(main())

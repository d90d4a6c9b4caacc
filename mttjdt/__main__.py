"""``python -m mttjdt ...`` (also what ``torchrun -m mttjdt train ...`` runs)."""

import sys

from mttjdt.cli import main

sys.exit(main())

"""``python -m fpj_bringup.faults``: the fault campaign (see :mod:`fpj_bringup.faults.cli`)."""

from __future__ import annotations

import sys

from fpj_bringup.faults.cli import main

if __name__ == "__main__":
    sys.exit(main())

"""``python -m fpj_studies.faults``: the fault campaign (see :mod:`fpj_studies.faults.cli`)."""

from __future__ import annotations

import sys

from fpj_studies.faults.cli import main

if __name__ == "__main__":
    sys.exit(main())

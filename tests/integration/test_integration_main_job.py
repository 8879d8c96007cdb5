"""The main job (``fpj-weld``, as installed) prints the KPI table and its weld's seam quality."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_main_job_prints_the_seam_quality(tmp_path: Path) -> None:
    from ament_index_python.packages import get_package_prefix

    exe = Path(get_package_prefix("fpj_studies")) / "lib" / "fpj_studies" / "fpj-weld"
    argv = ["--seam-length", "100", "--feed-rate", "750", "--quiet", "--output", str(tmp_path)]
    done = subprocess.run([str(exe), *argv], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    header = next(i for i, line in enumerate(lines) if "longest outside mm" in line)
    row = lines[header + 1].split()
    assert row[0] == "weld-0001"
    assert row[1] == "60..90"  # the evaluated seam: run-in 60 mm to 100 - 10 mm
    assert row[2] == "0.3..1"  # the default melt-layer window
    assert row[3].endswith("%") and row[-1] in ("PASS", "FAIL")

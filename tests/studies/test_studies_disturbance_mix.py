"""``scripts/disturbance_mix.py``: the σ²-additive mix of friction and advection variation."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import pytest

from fpj_studies.campaign import sigma_tf_factor, sigma_tf_within

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "disturbance_mix.py"
COLUMNS = ("table", "material", "feed_rate_mm_min", "temperature_setpoint_c", "profile")


def _csv(path: Path, sigmas: list[float], paper: list[float]) -> Path:
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow((*COLUMNS, "sigma_tf_c", "paper_sigma_tf_c"))
        for k, (s, p) in enumerate(zip(sigmas, paper, strict=True)):
            writer.writerow(("4", "pehd_6082", 150 + 300 * k, 240, "paper", s, p))
            writer.writerow(("4", "pehd_6082", 150 + 300 * k, 240, "fpj", 99.0, p))
    return path


def test_the_mix_of_known_unit_responses_is_found(tmp_path: Path) -> None:
    """Paper σ made from 5 % friction and 10 % advection (runs at 10 % / 20 %) comes back."""
    base, fric, adv = [0.3, 0.4], [1.0, 2.0], [2.0, 0.5]

    def sigma(a: float, b: float, k: int) -> float:
        fx, ax = fric[k] ** 2 - base[k] ** 2, adv[k] ** 2 - base[k] ** 2
        return math.sqrt(base[k] ** 2 + (a / 0.1) ** 2 * fx + (b / 0.2) ** 2 * ax)

    paper = [sigma(0.05, 0.10, k) for k in (0, 1)]
    args = [
        str(_csv(tmp_path / name, values, paper))
        for name, values in (("off.csv", base), ("f.csv", fric), ("a.csv", adv))
    ]
    run = subprocess.run(
        [sys.executable, str(SCRIPT), *args, "--friction", "pehd_6082=0.1", "--advection", "0.2"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "pehd_6082: friction 0.050, advection 0.100: log-RMS 0.000, 2 of 2" in run.stdout
    # the friction run alone, as measured, is off by its own ratios
    assert "as measured with the friction variation alone" in run.stdout
    bad = subprocess.run(
        [sys.executable, str(SCRIPT), str(tmp_path / "none.csv"), *args[1:], "--advection", "1"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "Traceback" not in bad.stderr


@pytest.mark.parametrize(("table", "factor"), [("4", 1.5), ("5", 2.0), ("6", 2.0)])
def test_sigma_tf_acceptance_factor(table: str, factor: float) -> None:
    assert sigma_tf_factor(table) == factor
    assert sigma_tf_within(4.0 * factor, 4.0, table)
    assert sigma_tf_within(4.0 / factor, 4.0, table)
    assert not sigma_tf_within(4.0 * factor * 1.01, 4.0, table)
    assert not sigma_tf_within(math.nan, 4.0, table)

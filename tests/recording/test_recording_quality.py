"""Seam quality (melt layer and T_J along the seam) and ``fpj-bag report / plot / compare``.

Synthetic bags get a known melt-layer profile over the seam position: the fraction in the
window, the longest stretch outside and the verdict are then known in closed form.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from pathlib import Path

import pytest

from fpj_common import topics
from fpj_recording.bag.analysis import load_weld_series
from fpj_recording.bag.errors import BagConfigError
from fpj_recording.bag.quality import (
    MeltWindowConfig,
    SeamQuality,
    parse_melt_window,
    seam_quality,
)
from fpj_recording.bag.reader import WeldBagReader
from fpj_recording.bag.synthetic import (
    SyntheticWeld,
    SyntheticWeldConfig,
    generate_weld,
    write_weld_bag,
)
from fpj_recording.bag.typestore import fpj_typestore
from fpj_recording.bag.writer import WeldBagConfig
from fpj_tools.cli import main

#: 200 mm seam at 600 mm/min: the evaluated seam (run-in 60, run-out 10) is 60..190 mm
CONFIG = SyntheticWeldConfig(weld_id="profiled", seam_length_mm=200.0, feed_rate_mm_min=600.0)


def _with_melt_profile(weld: SyntheticWeld, melt_at: Callable[[float], float]) -> SyntheticWeld:
    """``weld`` with the melt layer of every valid estimate set to ``melt_at(x)``."""
    store = fpj_typestore()
    cfg = weld.config
    messages = []
    for topic, msgtype, t_ns, data in weld.messages:
        if topic == topics.THERMAL_ESTIMATE:
            msg = store.deserialize_cdr(data, msgtype)
            if msg.valid:
                t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                x = (t - cfg.feed_start_s) * cfg.feed_speed_mm_s
                msg.melt_layer_thickness_mm = melt_at(x)
                data = bytes(store.serialize_cdr(msg, msgtype))
        messages.append((topic, msgtype, t_ns, data))
    return dataclasses.replace(weld, messages=messages)


def _profile(cold: tuple[float, float], hot: tuple[float, float]) -> Callable[[float], float]:
    def melt(x: float) -> float:
        if cold[0] <= x < cold[1]:
            return 0.2
        if hot[0] <= x < hot[1]:
            return 1.2
        return 0.5

    return melt


@pytest.fixture(scope="module")
def failing_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """12 mm too thin at 100..112 mm, 3 mm too thick at 150..153 mm."""
    weld = _with_melt_profile(generate_weld(CONFIG), _profile((100, 112), (150, 153)))
    return write_weld_bag(weld, WeldBagConfig(tmp_path_factory.mktemp("fail"))).path


@pytest.fixture(scope="module")
def passing_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Only 3 mm too thick at 150..153 mm."""
    weld = _with_melt_profile(generate_weld(CONFIG), _profile((0, 0), (150, 153)))
    return write_weld_bag(weld, WeldBagConfig(tmp_path_factory.mktemp("pass"))).path


def _quality(bag: Path, config: MeltWindowConfig | None = None) -> SeamQuality:
    with WeldBagReader(bag) as reader:
        return seam_quality(load_weld_series(reader), config)


def test_known_profile_gives_the_fraction_the_longest_stretch_and_fail(failing_bag: Path) -> None:
    q = _quality(failing_bag)
    assert q.seam_start_mm == pytest.approx(60.0, abs=0.1)
    assert q.seam_end_mm == pytest.approx(190.0, abs=0.1)
    spacing = 1.0  # mm between estimates (10 Hz at 10 mm/s): the nearest one holds ±0.5 mm
    assert q.fraction_in_window == pytest.approx(1 - 15 / 130, abs=2 * spacing / 130)
    assert q.longest_outside_mm == pytest.approx(12.0, abs=spacing)
    assert q.longest_outside_start_mm == pytest.approx(100.0, abs=spacing)
    assert q.melt_layer_min_mm == pytest.approx(0.2) and q.melt_layer_max_mm == pytest.approx(1.2)
    assert q.fraction_no_estimate == 0.0
    assert q.verdict == "FAIL"
    assert math.isfinite(q.joining_temperature_min_c) and q.estimates > 100


def test_short_excursions_pass_and_the_rule_is_configurable(passing_bag: Path) -> None:
    q = _quality(passing_bag)
    assert q.fraction_in_window == pytest.approx(127 / 130, abs=2.0 / 130)
    assert q.longest_outside_mm == pytest.approx(3.0, abs=1.0)
    assert q.verdict == "PASS"
    assert _quality(passing_bag, MeltWindowConfig(max_outside_mm=1.0)).verdict == "FAIL"
    wide = _quality(passing_bag, MeltWindowConfig(min_mm=0.1, max_mm=1.5))
    assert wide.fraction_in_window == 1.0 and wide.longest_outside_mm == 0.0


def test_a_weld_without_valid_estimates_has_no_verdict(tmp_path: Path) -> None:
    weld = _with_melt_profile(generate_weld(CONFIG), lambda x: math.nan)
    q = _quality(write_weld_bag(weld, WeldBagConfig(tmp_path)).path)
    assert q.verdict == "NO DATA" and q.fraction_in_window == 0.0


def test_melt_window_settings_are_validated() -> None:
    assert parse_melt_window("0.3-1.0") == (0.3, 1.0)
    assert parse_melt_window("0.2,0.8") == (0.2, 0.8)
    for bad in ("1.0-0.3", "x", "0.3", "0.3-1.0-2"):
        with pytest.raises(BagConfigError):
            parse_melt_window(bad)
    with pytest.raises(BagConfigError):
        MeltWindowConfig(min_fraction=1.5)


def test_report_prints_the_seam_quality(
    failing_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    out = tmp_path / "r.json"
    assert main(["report", str(failing_bag), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "in window" in text and "longest outside mm" in text and "FAIL" in text
    (row,) = json.loads(out.read_text())
    assert row["seam_verdict"] == "FAIL"
    assert row["seam_longest_outside_mm"] == pytest.approx(12.0, abs=1.0)
    assert main(["report", str(failing_bag), "--melt-window", "0.1-1.5"]) == 0
    assert "PASS" in capsys.readouterr().out


def test_bad_melt_window_is_a_one_line_error(
    failing_bag: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", str(failing_bag), "--melt-window", "1-0.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fpj-bag: error: ")


@pytest.mark.slow  # whole protocol / plot runs, seconds
def test_plot_and_compare(
    failing_bag: Path, passing_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    png = tmp_path / "w.png"
    assert main(["plot", str(failing_bag), "-o", str(png)]) == 0
    assert png.stat().st_size > 10_000
    overlay = tmp_path / "c.png"
    assert main(["compare", str(failing_bag), str(passing_bag), "--plot", str(overlay)]) == 0
    text = capsys.readouterr().out
    assert overlay.stat().st_size > 10_000
    line = next(x for x in text.splitlines() if x.startswith("longest outside mm"))
    cells = line.split()
    assert float(cells[3]) == pytest.approx(12.0, abs=1.0)  # first bag
    assert float(cells[5]) == pytest.approx(-9.0, abs=1.5)  # Δ of the second to the first
    verdict = next(x for x in text.splitlines() if x.startswith("verdict")).split()
    assert verdict[1:] == ["FAIL", "PASS", "differs"]


def test_play_and_compare_bad_input_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "junk.mcap").write_bytes(b"not a bag")
    for argv in (
        ["play", str(tmp_path / "junk.mcap")],
        ["play", str(tmp_path / "missing")],
        ["compare", str(tmp_path / "junk.mcap"), str(tmp_path / "junk.mcap")],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("fpj-bag: error: "), err


def test_play_rejects_missing_topics_and_bad_rates(
    passing_bag: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for extra in (["--topics", "/nope"], ["--rate", "0"], ["--start", "5", "--end", "1"]):
        assert main(["play", str(passing_bag), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("fpj-bag: error: "), err

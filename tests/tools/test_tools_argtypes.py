"""Seeds on every command line are uint32 (``WeldJob.msg``): a larger one is one line, exit 2."""

from __future__ import annotations

import argparse
from collections.abc import Callable

import pytest

from fpj_studies import campaign, identify_force, weld_main
from fpj_tools import sysid_main
from fpj_tools.argtypes import (
    SEED_MAX,
    bounded_int,
    finite_float,
    float_above,
    float_between,
    seed_int,
)


def test_seed_range() -> None:
    assert seed_int("0") == 0 and seed_int(str(SEED_MAX)) == SEED_MAX
    for bad in ("-1", str(SEED_MAX + 1), "1.5", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            seed_int(bad)
    assert bounded_int(2, 3)("3") == 3
    with pytest.raises(argparse.ArgumentTypeError, match=r"must lie in \[2, 3\], got 4"):
        bounded_int(2, 3)("4")
    for bad in ("nan", "inf", "-inf", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            finite_float(bad)


def test_float_above_refuses_the_bound_unless_inclusive() -> None:
    positive = float_above(0.0, unit="s")
    assert positive("0.3") == 0.3
    with pytest.raises(argparse.ArgumentTypeError, match=r"must be > 0 s, got '0'"):
        positive("0")
    with pytest.raises(argparse.ArgumentTypeError, match="finite"):
        positive("inf")
    non_negative = float_above(0.0, inclusive=True)
    assert non_negative("0") == 0.0
    with pytest.raises(argparse.ArgumentTypeError, match=r"must be >= 0, got '-0.1'"):
        non_negative("-0.1")


def test_float_between_takes_both_bounds_and_names_the_unit() -> None:
    band = float_between(0.0, 200.0, "K")
    assert band("0") == 0.0 and band("200") == 200.0
    with pytest.raises(argparse.ArgumentTypeError, match=r"must lie in \[0, 200\] \(K\), got 201"):
        band("201")
    with pytest.raises(argparse.ArgumentTypeError, match="finite"):
        band("nan")


@pytest.mark.parametrize("option", ["--friction-velocity-coeff", "--table3-weight"])
def test_calibrate_plant_refuses_a_negative_coefficient(option: str, capsys) -> None:
    """``scripts/calibrate_plant.py --friction-velocity-coeff -1`` (or a weight): one line, 2."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "scripts" / "calibrate_plant.py"
    spec = importlib.util.spec_from_file_location("calibrate_plant", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    with pytest.raises(SystemExit) as exc:
        module.main([option, "-1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "must be >= 0, got '-1'" in err[-1] and "Traceback" not in "\n".join(err)


@pytest.mark.parametrize(
    ("main", "argv", "name"),
    [
        (weld_main.main, ["--seed", str(SEED_MAX + 1)], "fpj-weld"),
        (campaign.main, ["--seed", str(SEED_MAX + 1)], "fpj-campaign"),
        (identify_force.main, ["--seed", "-1"], "fpj-identify-force"),
        # PS k runs with seed + k - 1: the last of the ten must be a uint32 too
        (sysid_main.main, ["run", "out", "--seed", str(SEED_MAX - 8)], "fpj-sysid run"),
    ],
)
def test_every_seed_option_is_a_uint32(
    main: Callable[[list[str]], int],
    argv: list[str],
    name: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"{name}: error: argument --seed: must lie in [0, ")

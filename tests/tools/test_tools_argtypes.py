"""Seeds on every command line are uint32 (``WeldJob.msg``): a larger one is one line, exit 2."""

from __future__ import annotations

import argparse
from collections.abc import Callable

import pytest

from fpj_studies import campaign, identify_force, weld_main
from fpj_tools import sysid_main
from fpj_tools.argtypes import SEED_MAX, bounded_int, finite_float, seed_int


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

"""Fixtures of the bringup tests: synthetic welds and the bags written from them."""

from __future__ import annotations

from pathlib import Path

import pytest

from fpj_bringup.bag.synthetic import (
    SyntheticWeld,
    SyntheticWeldConfig,
    generate_weld,
    write_weld_bag,
)
from fpj_bringup.bag.writer import WeldBagConfig


@pytest.fixture(scope="session")
def weld() -> SyntheticWeld:
    """A complete synthetic weld (100 mm seam at 600 mm/min, all WELD_TOPICS)."""
    return generate_weld(SyntheticWeldConfig())


@pytest.fixture(scope="session")
def aborted_weld() -> SyntheticWeld:
    """A weld aborted at 80 mm of a 100 mm seam (window ends with FEED)."""
    return generate_weld(SyntheticWeldConfig(weld_id="aborted-80", abort_at_mm=80.0, seed=3))


@pytest.fixture(scope="session")
def mcap_bag(weld: SyntheticWeld, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``weld`` written as a closed MCAP bag."""
    out = tmp_path_factory.mktemp("mcap")
    return write_weld_bag(weld, WeldBagConfig(out)).path


@pytest.fixture(scope="session")
def sqlite_bag(weld: SyntheticWeld, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``weld`` written as a closed sqlite3 bag."""
    out = tmp_path_factory.mktemp("sqlite3")
    return write_weld_bag(weld, WeldBagConfig(out, storage="sqlite3")).path

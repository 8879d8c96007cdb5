"""The Tables 4–6 campaign runs on the weld engine: rows come back in order, with their bags."""

from __future__ import annotations

from pathlib import Path

import pytest

from fpj_studies.campaign import CAMPAIGN_PROFILES, campaign_rows, run_campaign, write_tables
from fpj_studies.engine import EngineOptions

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_campaign_rows_on_two_workers(tmp_path: Path) -> None:
    rows = [r for r in campaign_rows(["4"]) if r.feed_rate_mm_min == 750.0][:2]
    results = run_campaign(
        rows, tmp_path, seam_length_mm=90.0, seed=3, engine=EngineOptions(workers=2)
    )
    # row by row, each row with every profile in the order of the side-by-side table
    assert [(r.row, r.profile) for r in results] == [
        (row, profile) for row in rows for profile in CAMPAIGN_PROFILES
    ]
    for result in results:
        assert result.phase == "DONE", result.message
        assert result.goals["recorded"]  # every message the machine published is in the bag
        assert Path(result.bag).is_dir()
        assert Path(result.bag).parent == tmp_path / "bags" / result.profile
    md, csv_path = write_tables(results, tmp_path)
    lines = csv_path.read_text(encoding="utf-8").splitlines()
    assert md.is_file() and len(lines) == 1 + len(rows) * len(CAMPAIGN_PROFILES)


@pytest.mark.filterwarnings("ignore:Port .* is already in use")
def test_campaign_on_an_existing_cluster(tmp_path: Path) -> None:
    from distributed import LocalCluster

    rows = [r for r in campaign_rows(["4"]) if r.feed_rate_mm_min == 750.0][:1]
    with LocalCluster(
        n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        options = EngineOptions(scheduler=cluster.scheduler_address)
        (result,) = run_campaign(
            rows, tmp_path, seam_length_mm=90.0, profiles=("fpj",), engine=options
        )
        assert result.phase == "DONE", result.message
        assert len(cluster.workers) == 1  # the engine left the cluster it did not start

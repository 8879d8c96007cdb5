"""scripts/diagnose_offset.py: which welds it runs (the welds themselves are the campaign's)."""

from __future__ import annotations

import runpy
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "diagnose_offset.py"


def test_a_table_gives_the_papers_rows_as_the_campaign_welds_them() -> None:
    from fpj_studies.campaign import campaign_rows

    jobs = runpy.run_path(str(SCRIPT), run_name="diagnose_offset")["_jobs"]
    table6 = jobs("6")
    assert table6 == [r.job(seam_length_mm=200.0, seed=0) for r in campaign_rows(("6",))]
    assert {j.material for j in table6} == {"ppscf_2024"}
    assert {j.force_setpoint_n for j in table6} == {2500.0}
    assert len(jobs(None)) == 6 and {j.force_setpoint_n for j in jobs(None)} == {2000.0}

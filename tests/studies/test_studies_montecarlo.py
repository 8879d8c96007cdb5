"""A small Monte Carlo study on a local cluster of 2 workers: SIGKILL, resume, determinism.

2 rows × 3 draws × the profiles, 90 mm seams (about 1 s of wall time per weld). One worker is
killed with SIGKILL in the middle of a weld: its weld is re-run on another worker, every weld
is in the CSV exactly once with the seed of its draw, and the summary counts the retry. The
same study run again (on 1 worker, so on other domains and in another order) and a study
interrupted after 2 welds and resumed give the same numbers.
"""

from __future__ import annotations

import csv
import ipaddress
import os
import signal
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest

from fpj_studies.engine import EngineOptions, WeldEngine
from fpj_studies.montecarlo import (
    PROFILES,
    StudyResult,
    draw_seed,
    run_study,
    study_settings,
)

pytestmark = [pytest.mark.ros, pytest.mark.slow]

GRID = """
- {material: pehd_6082, feed_rate_mm_min: 750, temperature_setpoint_c: 240,
   force_setpoint_n: 2000}
- {material: pa6gf30_6082, feed_rate_mm_min: 600, temperature_setpoint_c: 260,
   force_setpoint_n: 2000}
"""
DRAWS = 3
#: columns that may differ between two runs of the same study
RUN_COLUMNS = ("wall_time_s",)


def _settings(tmp: Path) -> Any:
    grid = tmp / "grid.yaml"
    grid.write_text(GRID, encoding="utf-8")
    args = SimpleNamespace(
        monte_carlo=DRAWS,
        uncertainty=None,
        grid=grid,
        tables="4",
        profiles=",".join(PROFILES),
        seed=11,
        seam_length=90.0,
        no_bags=True,
    )
    return study_settings(args)


def _lines(result: StudyResult) -> list[dict[str, str]]:
    with (result.output / "welds.csv").open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _numbers(result: StudyResult) -> list[dict[str, str]]:
    return [{k: v for k, v in line.items() if k not in RUN_COLUMNS} for line in _lines(result)]


def _listening_addresses(pids: list[int]) -> set[str]:
    import psutil

    out = set()
    for pid in pids:
        for proc in (psutil.Process(pid), psutil.Process(pid).parent()):
            for conn in proc.net_connections(kind="tcp"):
                if conn.status == psutil.CONN_LISTEN:
                    out.add(conn.laddr.ip)
    return out


@pytest.fixture(scope="module")
def killed_study(tmp_path_factory: pytest.TempPathFactory) -> tuple[StudyResult, dict]:
    """The study on 2 workers, one SIGKILLed 0.5 s into a weld."""
    tmp = tmp_path_factory.mktemp("killed")
    settings, model = _settings(tmp)
    seen: dict[str, Any] = {"killed": None, "listening": set()}

    def kill_one(engine: WeldEngine, _key: str) -> None:
        if seen["killed"] is not None:
            return
        seen["listening"] = _listening_addresses(engine.worker_pids)
        pids = engine.client.run(os.getpid)
        busy = [addr for addr, keys in engine.client.processing().items() if keys]
        if not busy:
            return
        time.sleep(0.5)  # into the weld
        seen["killed"] = (pids[busy[0]], engine.client.processing()[busy[0]])
        os.kill(pids[busy[0]], signal.SIGKILL)

    result = run_study(
        settings,
        model,
        tmp / "study",
        engine=EngineOptions(workers=2),
        progress=False,
        on_weld=kill_one,
    )
    return result, seen


def test_every_weld_once_with_its_seed_after_a_worker_was_killed(
    killed_study: tuple[StudyResult, dict],
) -> None:
    result, seen = killed_study
    assert seen["killed"] is not None, "no worker was busy to be killed"
    lines = _lines(result)
    keys = [line["key"] for line in lines]
    assert len(keys) == len(set(keys)) == 2 * DRAWS * len(PROFILES) == result.planned
    for line in lines:
        assert int(line["seed"]) == draw_seed(11, int(line["draw"]))
        assert line["phase"] == "DONE", line["message"]
    assert result.retried, "the killed worker's weld was not re-run"
    assert set(result.retried) <= set(keys)
    summary = result.summary.read_text(encoding="utf-8")
    assert f"Retried after a worker died: {len(result.retried)}." in summary
    assert len(result.retried) >= 1


def test_the_local_cluster_listens_on_localhost_only(
    killed_study: tuple[StudyResult, dict],
) -> None:
    _result, seen = killed_study
    assert seen["listening"], "found no listening socket of the workers"
    assert all(ipaddress.ip_address(ip).is_loopback for ip in seen["listening"])


def test_outputs_are_written(killed_study: tuple[StudyResult, dict]) -> None:
    result, _seen = killed_study
    names = {p.name for p in result.plots}
    assert "distributions.png" in names
    assert {f"worst-{p}.png" for p in PROFILES} <= names
    assert not (result.output / "bags").exists()  # --no-bags
    assert not (result.output / ".scratch").exists()
    assert (result.output / "worst").is_dir()  # the worst weld was run again with its bag


def test_the_same_study_again_gives_identical_numbers(
    killed_study: tuple[StudyResult, dict], tmp_path: Path
) -> None:
    reference, _seen = killed_study
    settings, model = _settings(tmp_path)
    again = run_study(
        settings, model, tmp_path / "again", engine=EngineOptions(workers=1), progress=False
    )
    assert _numbers(again) == _numbers(reference)
    assert not again.retried


def test_an_interrupted_study_resumes_with_only_the_missing_welds(
    killed_study: tuple[StudyResult, dict], tmp_path: Path
) -> None:
    reference, _seen = killed_study
    settings, model = _settings(tmp_path)
    done: list[str] = []

    def interrupt(_engine: WeldEngine, key: str) -> None:
        done.append(key)
        if len(done) == 2:
            raise KeyboardInterrupt

    out = tmp_path / "resumed"
    engine = EngineOptions(workers=2)
    with pytest.raises(KeyboardInterrupt):
        run_study(settings, model, out, engine=engine, progress=False, on_weld=interrupt)
    with (out / "welds.csv").open(newline="", encoding="utf-8") as f:
        assert sorted(line["key"] for line in csv.DictReader(f)) == sorted(done)
    from fpj_studies.errors import StudyError

    with pytest.raises(StudyError, match="--resume"):
        run_study(settings, model, out, engine=engine, progress=False)
    resumed = run_study(settings, model, out, engine=engine, progress=False, resume=True)
    assert resumed.run is not None
    assert resumed.run.done == reference.planned - 2
    assert _numbers(resumed) == _numbers(reference)

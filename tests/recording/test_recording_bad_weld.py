"""The recorder never dies on one weld: bad weld ids, unusable output folders (issue 15)."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest

from fpj_common.weld_ids import NAME_MAX_BYTES, WELD_ID_MAX_CHARS, weld_id_problem
from fpj_recording.bag.reader import WeldBagReader
from fpj_recording.bag.recording import RecorderConfig, WeldRecording, output_dir_problem
from fpj_recording.bag.writer import WeldBagConfig, WeldBagWriter, bag_name

PLUNGE, FEED, DONE = 1, 2, 4


def test_weld_id_limit_is_what_a_bag_can_be_named_after(tmp_path: Path) -> None:
    assert WELD_ID_MAX_CHARS == 222
    assert weld_id_problem("x" * WELD_ID_MAX_CHARS) == ""
    reason = weld_id_problem("x" * (WELD_ID_MAX_CHARS + 1))
    assert "longer than 222" in reason and "255-byte" in reason
    # the longest id gives a bag (both storages) whose every file name fits NAME_MAX
    for storage in ("mcap", "sqlite3"):
        out = tmp_path / storage
        with WeldBagWriter(WeldBagConfig(out, storage=storage), weld_id="é" * 222) as writer:
            pass
        names = [p.name for p in writer.path.iterdir()] + [writer.path.name]
        assert max(len(n.encode()) for n in names) <= NAME_MAX_BYTES
    name = bag_name("x" * 222, datetime.now(UTC))
    assert len(name) + len(".db3-journal") == NAME_MAX_BYTES


def _status(rec: WeldRecording, weld_id: str, phase: int, t_ns: int) -> None:
    rec.status(weld_id=weld_id, phase=phase, job={"weld_id": weld_id}, log_time_ns=t_ns)
    rec.record("/fpj/machine/weld_status", t_ns, b"\\x00\\x01\\x00\\x00")
    if phase == DONE:
        rec.finished({"phase": "DONE"}, log_time_ns=t_ns)


def test_a_weld_that_cannot_be_recorded_is_reported_and_the_next_is_recorded(
    tmp_path: Path,
) -> None:
    errors: list[str] = []
    states: list[Any] = []
    rec = WeldRecording(
        RecorderConfig(tmp_path, close_delay_s=0.0),
        on_error=errors.append,
        on_state=states.append,
    )
    rec.add_topic("/fpj/machine/weld_status", "fpj_interfaces/msg/WeldStatus")
    long_id = "L" * 300
    for k, phase in enumerate((PLUNGE, PLUNGE, PLUNGE, FEED, DONE)):
        _status(rec, long_id, phase, 1_000 + k)
    assert len(errors) == 1  # tried once, not at every PLUNGE status
    assert "not recorded" in errors[0] and "File name too long" in errors[0]
    assert [(s.weld_id, s.state) for s in states] == [(long_id, "not_recorded")]
    for k, phase in enumerate((PLUNGE, FEED, DONE)):
        _status(rec, "good", phase, 2_000 + k)
    assert [s.state for s in states[1:]] == ["recording", "closed"]
    with WeldBagReader(Path(states[-1].path)) as reader:
        assert reader.weld_id == "good" and reader.message_count == 3
    # the same (bad) id again later is tried again (it is another weld)
    _status(rec, long_id, PLUNGE, 3_000)
    assert len(errors) == 2


@pytest.mark.parametrize("kind", ["proc", "file", "below_file"])
def test_output_dir_problem(tmp_path: Path, kind: str) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    path = {"proc": Path("/proc/x"), "file": blocker, "below_file": blocker / "bags"}[kind]
    problem = output_dir_problem(path)
    assert problem.startswith(f"output folder {path} ")
    assert "\\n" not in problem
    assert output_dir_problem(tmp_path / "new" / "bags") == ""
    assert not (tmp_path / "new").exists()  # no trace: the folders it made are gone again
    (tmp_path / "old").mkdir()
    assert output_dir_problem(tmp_path / "old") == ""
    assert list((tmp_path / "old").iterdir()) == []  # the probe file is gone

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path

import pytest
from ruamel.yaml import YAML

from fpj_common import topics
from fpj_recording.bag.errors import (
    BagConfigError,
    BagExistsError,
    BagWriteError,
    TruncatedBagError,
    UnknownTypeError,
)
from fpj_recording.bag.reader import WeldBagReader
from fpj_recording.bag.synthetic import SyntheticWeld, write_weld_bag
from fpj_recording.bag.typestore import WELD_TOPIC_TYPES
from fpj_recording.bag.writer import WeldBagConfig, WeldBagWriter, bag_name

STARTED = datetime(2021, 6, 1, 12, 0, 0, tzinfo=UTC)


def _child_env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}


def test_bag_name_from_weld_id_and_utc_start() -> None:
    local = datetime(2021, 6, 1, 14, 0, 0, 123456, tzinfo=timezone(timedelta(hours=2)))
    assert bag_name("weld-0007", local) == "weld-0007_20210601T120000.123Z"
    assert bag_name("a/b c", STARTED) == "a-b-c_20210601T120000.000Z"
    assert bag_name("", STARTED) == "weld_20210601T120000.000Z"


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_round_trip_keeps_every_message_byte_for_byte(
    weld: SyntheticWeld, storage: str, request: pytest.FixtureRequest
) -> None:
    bag = request.getfixturevalue(f"{'sqlite' if storage == 'sqlite3' else 'mcap'}_bag")
    with WeldBagReader(bag) as reader:
        assert reader.complete
        assert reader.storage == storage
        got = [(m.topic, m.msgtype, m.log_time_ns, m.data) for m in reader.messages()]
        for topic in topics.WELD_TOPICS:
            assert reader.topics[topic].count == weld.count(topic) > 0
            assert reader.topics[topic].type_hash.startswith("RIHS01_")
    # same multiset; stable order per topic
    assert sorted(got) == sorted(weld.messages)
    for topic in topics.WELD_TOPICS:
        assert [m for m in got if m[0] == topic] == [m for m in weld.messages if m[0] == topic]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_reader_opens_its_bag_once_and_reads_nested_topics(
    weld: SyntheticWeld,
    storage: str,
    request: pytest.FixtureRequest,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Topic reads share one rosbags reader; an iteration inside another gets its own."""
    bag = request.getfixturevalue(f"{'sqlite' if storage == 'sqlite3' else 'mcap'}_bag")
    opened: list[object] = []
    original = WeldBagReader._rosbags_reader

    def counting(self: WeldBagReader) -> object:
        opened.append(original(self))
        return opened[-1]

    monkeypatch.setattr(WeldBagReader, "_rosbags_reader", counting)
    first, second = topics.WELD_TOPICS[0], topics.WELD_TOPICS[1]
    with WeldBagReader(bag) as reader:
        for topic in topics.WELD_TOPICS:
            assert sum(1 for _ in reader.decoded(topic)) == weld.count(topic)
        assert len(opened) == 1
        pairs = 0
        for outer in reader.messages([first]):
            inner = [m.data for m in reader.messages([second])]
            assert inner == [m[3] for m in weld.messages if m[0] == second]
            assert outer.topic == first
            pairs += 1
            if pairs == 3:
                break
        assert weld.count(first) > pairs == 3
        assert len(opened) == 1 + pairs  # the nested ones, each closed after its iteration
        assert [m.data for m in reader.messages([first])][:1]  # the shared one is free again
        assert len(opened) == 1 + pairs
    assert reader._reader is None


def test_metadata_is_rosbag2_v9_with_job_outcome_and_hashes(
    mcap_bag: Path, weld: SyntheticWeld
) -> None:
    info = YAML(typ="safe").load((mcap_bag / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["message_count"] == len(weld.messages)
    custom = info["custom_data"]
    assert custom["fpj.complete"] == "true"
    assert json.loads(custom["fpj.job"])["feed_rate_mm_min"] == weld.config.feed_rate_mm_min
    outcome = json.loads(custom["fpj.outcome"])
    assert outcome["phase"] == "DONE"
    assert outcome["spindle_commands_clamped"] == weld.counters["spindle_commands_clamped"]
    hashes = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
        for t in info["topics_with_message_count"]
    }
    assert all(h.startswith("RIHS01_") for h in hashes.values())
    with WeldBagReader(mcap_bag) as reader:
        assert reader.job == json.loads(custom["fpj.job"])
        assert reader.outcome == outcome
        assert reader.weld_id == weld.config.weld_id


def test_existing_bag_is_not_overwritten(weld: SyntheticWeld, tmp_path: Path) -> None:
    config = WeldBagConfig(tmp_path)
    bag = write_weld_bag(weld, config, started=STARTED).path
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    with pytest.raises(BagExistsError, match="exists already"):
        WeldBagWriter(config, weld_id=weld.config.weld_id, started=STARTED).open()
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_unwritable_output_folder_is_a_clear_error(tmp_path: Path, storage: str) -> None:
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the output folder should be")
    writer = WeldBagWriter(WeldBagConfig(blocker / "bags", storage=storage), weld_id="w1")
    with pytest.raises(BagWriteError, match="cannot create bag"):
        writer.open()
    assert not writer.is_open


def test_writes_to_unregistered_topic_or_closed_bag_fail(tmp_path: Path) -> None:
    writer = WeldBagWriter(WeldBagConfig(tmp_path), weld_id="w2").open()
    with pytest.raises(UnknownTypeError, match="not registered"):
        writer.write("/nowhere", 1, b"\x00\x01\x00\x00")
    writer.add_topic(topics.AXIS_STATE, WELD_TOPIC_TYPES[topics.AXIS_STATE])
    writer.add_topic(topics.AXIS_STATE, WELD_TOPIC_TYPES[topics.AXIS_STATE])  # idempotent
    with pytest.raises(UnknownTypeError, match="recorded as"):
        writer.add_topic(topics.AXIS_STATE, WELD_TOPIC_TYPES[topics.WELD_STATUS])
    path = writer.close()
    with pytest.raises(BagWriteError, match="not open"):
        writer.write(topics.AXIS_STATE, 1, b"")
    with WeldBagReader(path) as reader:
        assert reader.message_count == 0


@pytest.mark.parametrize(
    "kwargs",
    [
        {"storage": "rosbag1"},
        {"flush_interval_s": 0.0},
        {"flush_interval_s": float("nan")},
        {"chunk_max_bytes": 10},
    ],
)
def test_config_validation(tmp_path: Path, kwargs: dict[str, object]) -> None:
    with pytest.raises(BagConfigError):
        WeldBagConfig(tmp_path, **kwargs)  # type: ignore[arg-type]


DISK_FULL_CHILD = textwrap.dedent(
    """
    import json, resource, signal, sys
    from pathlib import Path
    from fpj_recording.bag.errors import BagWriteError
    from fpj_recording.bag.synthetic import generate_weld, write_weld_bag
    from fpj_recording.bag.writer import WeldBagConfig
    out, storage, limit = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
    weld = generate_weld()
    config = WeldBagConfig(out, storage=storage, flush_interval_s=1e6, chunk_max_bytes=1 << 26)
    writer = write_weld_bag(weld, config, upto=0, close=False)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))  # "disk full" for the storage file
    flushed, error = 0, None
    for i, (topic, _, t_ns, data) in enumerate(weld.messages):
        try:
            writer.write(topic, t_ns, data)
            if (i + 1) % 200 == 0:
                writer.flush()
                flushed = i + 1
        except BagWriteError as exc:
            error = str(exc)
            break
    try:
        writer.close()
        closed = "closed"
    except BagWriteError as exc:
        closed = str(exc)
    path = str(writer.path)
    print(json.dumps({"flushed": flushed, "error": error, "closed": closed, "path": path}))
    """
)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_disk_full_is_a_clear_error_and_keeps_what_was_flushed(
    weld: SyntheticWeld, tmp_path: Path, storage: str
) -> None:
    """A real write failure (file size limit, EFBIG like ENOSPC) mid-weld, in a child process."""
    result = subprocess.run(
        [sys.executable, "-c", DISK_FULL_CHILD, str(tmp_path), storage, str(300 * 1024)],
        capture_output=True,
        text=True,
        env=_child_env(),
        timeout=120,
        check=True,
    )
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["error"] is not None and "cannot write bag" in report["error"]
    assert "left truncated" in report["closed"]
    assert report["flushed"] >= 200
    bag = Path(report["path"])
    with pytest.raises(TruncatedBagError, match="truncated"):
        WeldBagReader(bag)
    with WeldBagReader(bag, allow_truncated=True) as reader:
        assert not reader.complete
        got = [(m.topic, m.msgtype, m.log_time_ns, m.data) for m in reader.messages()]
    assert len(got) >= report["flushed"]
    assert sorted(got) == sorted(weld.messages[: len(got)])

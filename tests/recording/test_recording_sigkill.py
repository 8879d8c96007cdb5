"""A recorder killed with SIGKILL mid-weld: everything flushed before the kill stays readable."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from fpj_recording.bag.errors import TruncatedBagError
from fpj_recording.bag.reader import WeldBagReader
from fpj_recording.bag.synthetic import SyntheticWeld

CHILD = textwrap.dedent(
    """
    import json, sys, time
    from pathlib import Path
    from fpj_recording.bag.synthetic import generate_weld, write_weld_bag
    from fpj_recording.bag.writer import WeldBagConfig
    out, storage, mode = Path(sys.argv[1]), sys.argv[2], sys.argv[3]
    weld = generate_weld()
    if mode == "explicit":  # only explicit flushes: exactly the first 1000 messages are safe
        config = WeldBagConfig(out, storage=storage, flush_interval_s=1e6, chunk_max_bytes=1 << 26)
    else:  # default flush policy, writing continuously when killed
        config = WeldBagConfig(out, storage=storage)
    writer = write_weld_bag(weld, config, upto=0, close=False)
    print(json.dumps({"path": str(writer.path)}), flush=True)
    for i, (topic, _, t_ns, data) in enumerate(weld.messages):
        writer.write(topic, t_ns, data)
        if mode == "explicit" and i + 1 == 1000:
            writer.flush()
        if i + 1 == 1300:
            print("WRITTEN", flush=True)
            if mode == "explicit":
                time.sleep(600)
        if mode == "busy":
            time.sleep(0.0005)
    time.sleep(600)
    """
)


def _run_and_kill(tmp_path: Path, storage: str, mode: str) -> Path:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(tmp_path), storage, mode],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        assert child.stdout is not None
        bag = Path(json.loads(child.stdout.readline())["path"])
        assert child.stdout.readline().strip() == "WRITTEN"
        os.kill(child.pid, signal.SIGKILL)
        assert child.wait(timeout=30) == -signal.SIGKILL
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    return bag


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_sigkill_keeps_exactly_the_flushed_messages(
    weld: SyntheticWeld, tmp_path: Path, storage: str
) -> None:
    bag = _run_and_kill(tmp_path, storage, "explicit")
    with pytest.raises(TruncatedBagError, match="allow-truncated"):
        WeldBagReader(bag)
    with WeldBagReader(bag, allow_truncated=True) as reader:
        assert not reader.complete
        assert reader.job is not None and reader.job["weld_id"] == weld.config.weld_id
        got = [(m.topic, m.msgtype, m.log_time_ns, m.data) for m in reader.messages()]
    assert len(got) == 1000
    assert sorted(got) == sorted(weld.messages[:1000])


def test_sigkill_while_writing_continuously_leaves_a_readable_prefix(
    weld: SyntheticWeld, tmp_path: Path
) -> None:
    bag = _run_and_kill(tmp_path, "mcap", "busy")
    with WeldBagReader(bag, allow_truncated=True) as reader:
        got = [(m.topic, m.msgtype, m.log_time_ns, m.data) for m in reader.messages()]
    # the default policy flushes every 0.25 s of log time (~80 messages): of the 1300 messages
    # written before the kill at most the last 0.25 s can be missing
    assert len(got) >= 1000
    assert sorted(got) == sorted(weld.messages[: len(got)])

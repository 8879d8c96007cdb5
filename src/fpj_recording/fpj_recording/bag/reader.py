"""Reading weld bags, complete or truncated (recorder killed mid-weld).

A complete bag is read with ``rosbags``. A truncated bag is read only on request
(``allow_truncated=True``):

- MCAP: :func:`scan_mcap` walks the records from the start of the file and keeps everything up to
  the last complete top-level record (chunk); a partial record at the end is dropped.
- sqlite3: the database and its rollback journal are copied to a temporary folder and opened
  there, so SQLite rolls the unfinished transaction back; every committed message is read.

Messages are decoded with the definitions stored in the bag itself (ROS 2 Jazzy types and the
bag's ``ros2msg`` schemas), so a bag stays readable when ``fpj_interfaces`` changes later.
"""

from __future__ import annotations

import json
import shutil
import sqlite3
import struct
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.typesys import TypesysError, get_types_from_msg
from ruamel.yaml import YAML, YAMLError

from .errors import NotABagError, TruncatedBagError, UnknownTypeError
from .typestore import fpj_typestore, new_typestore
from .writer import KEY_COMPLETE, KEY_JOB, KEY_OUTCOME, KEY_WELD_ID

if TYPE_CHECKING:
    from collections.abc import Iterable, Iterator

    from rosbags.typesys.store import Typestore

MCAP_MAGIC = b"\x89MCAP0\r\n"
_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x03, 0x04, 0x05, 0x06
_OP_FOOTER, _OP_DATA_END = 0x02, 0x0F


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag."""

    topic: str
    msgtype: str
    count: int
    type_hash: str


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, type, log time (ns) and the raw CDR bytes."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


@dataclass(frozen=True)
class McapScan:
    """What :func:`scan_mcap` recovered from an MCAP file."""

    schemas: dict[int, tuple[str, str, str]]  # id -> (name, encoding, data)
    channels: dict[int, tuple[str, int, str]]  # id -> (topic, schema id, RIHS01 hash)
    messages: list[tuple[int, int, bytes]]  # (channel id, log time ns, data)
    complete: bool  # the file ends with a footer and the closing magic
    valid_bytes: int  # bytes up to the end of the last complete record


def _mcap_string(buf: memoryview, pos: int) -> tuple[str, int]:
    (size,) = struct.unpack_from("<I", buf, pos)
    return bytes(buf[pos + 4 : pos + 4 + size]).decode(), pos + 4 + size


def _decompress(data: bytes, compression: str) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        from rosbags.rosbag2.storage_mcap import zstd

        return bytes(zstd.decompress(data))
    if compression == "lz4":
        from lz4.frame import decompress

        return bytes(decompress(data))
    msg = f"unsupported MCAP chunk compression {compression!r}"
    raise TruncatedBagError(msg)


def _scan_records(buf: memoryview, scan: McapScan, *, top_level: bool) -> tuple[int, bool]:
    """Walk MCAP records of ``buf``; returns (end of the last complete record, footer seen)."""
    pos = 8 if top_level else 0
    while pos + 9 <= len(buf):
        opcode = buf[pos]
        (length,) = struct.unpack_from("<Q", buf, pos + 1)
        body_start = pos + 9
        body_end = body_start + length
        if body_end > len(buf):
            break  # partial record: the file ends inside it
        body = buf[body_start:body_end]
        if opcode == _OP_SCHEMA:
            (sid,) = struct.unpack_from("<H", body, 0)
            name, p = _mcap_string(body, 2)
            encoding, p = _mcap_string(body, p)
            data, _ = _mcap_string(body, p)
            scan.schemas[sid] = (name, encoding, data)
        elif opcode == _OP_CHANNEL:
            cid, sid = struct.unpack_from("<HH", body, 0)
            topic, p = _mcap_string(body, 4)
            _, p = _mcap_string(body, p)  # message encoding
            (meta_len,) = struct.unpack_from("<I", body, p)
            meta: dict[str, str] = {}
            p += 4
            meta_end = min(p + meta_len, len(body))
            while p < meta_end:
                key, p = _mcap_string(body, p)
                meta[key], p = _mcap_string(body, p)
            scan.channels[cid] = (topic, sid, meta.get("topic_type_hash", ""))
        elif opcode == _OP_MESSAGE:
            cid, _, log_time, _ = struct.unpack_from("<HIQQ", body, 0)
            scan.messages.append((cid, log_time, bytes(body[22:])))
        elif opcode == _OP_CHUNK and top_level:
            _, _, size, _ = struct.unpack_from("<QQQI", body, 0)
            compression, p = _mcap_string(body, 28)
            (csize,) = struct.unpack_from("<Q", body, p)
            raw = _decompress(bytes(body[p + 8 : p + 8 + csize]), compression)
            if len(raw) != size:
                break
            _scan_records(memoryview(raw), scan, top_level=False)
        elif opcode in (_OP_FOOTER, _OP_DATA_END) and top_level:
            end = body_end
            if opcode == _OP_FOOTER:
                return end, bytes(buf[end : end + 8]) == MCAP_MAGIC
        pos = body_end
    return pos, False


def scan_mcap(path: Path) -> McapScan:
    """Recover schemas, channels and messages of an MCAP file, complete or truncated.

    Everything up to the last complete top-level record is kept; a record cut by the end of
    the file (a chunk being written when the recorder was killed) is dropped.

    Raises:
        NotABagError: the file does not start with the MCAP magic.
    """
    data = path.read_bytes()
    if not data.startswith(MCAP_MAGIC):
        msg = f"{path} is not an MCAP file"
        raise NotABagError(msg)
    scan = McapScan({}, {}, [], complete=False, valid_bytes=0)
    end, complete = _scan_records(memoryview(data), scan, top_level=True)
    return McapScan(scan.schemas, scan.channels, scan.messages, complete, end)


def _read_metadata_yaml(bag_dir: Path) -> dict[str, Any]:
    meta = bag_dir / "metadata.yaml"
    if not meta.is_file():
        return {}
    try:
        loaded = YAML(typ="safe").load(meta.read_text())
    except (YAMLError, OSError, UnicodeDecodeError) as exc:
        msg = f"{meta} is not valid YAML: {str(exc).splitlines()[0]}"
        raise NotABagError(msg) from None
    if not isinstance(loaded, dict) or "rosbag2_bagfile_information" not in loaded:
        msg = f"{meta} is not rosbag2 metadata"
        raise NotABagError(msg)
    info = loaded["rosbag2_bagfile_information"]
    if not isinstance(info, dict):
        msg = f"{meta}: rosbag2_bagfile_information is a {type(info).__name__}, not a mapping"
        raise NotABagError(msg)
    return info


def _locate(path: Path) -> tuple[Path, Path, str]:
    """(bag folder, storage file, storage id) of a bag folder or storage file path."""
    if not path.exists():
        msg = f"{path}: no such bag"
        raise NotABagError(msg)
    if path.is_file():
        if path.suffix not in {".mcap", ".db3"}:
            msg = f"{path} is not a bag (expected a bag folder, .mcap or .db3)"
            raise NotABagError(msg)
        return path.parent, path, "mcap" if path.suffix == ".mcap" else "sqlite3"
    info = _read_metadata_yaml(path)
    files = [path / Path(name).name for name in info.get("relative_file_paths", [])]
    if not files:
        files = sorted([*path.glob("*.mcap"), *path.glob("*.db3")])
    if not files:
        msg = f"{path} is not a bag (no metadata.yaml, no .mcap / .db3 file)"
        raise NotABagError(msg)
    if len(files) > 1:
        msg = f"{path} is split into {len(files)} files; weld bags have one"
        raise NotABagError(msg)
    storage = files[0]
    if not storage.is_file():
        msg = f"{path}: storage file {storage.name} is missing"
        raise NotABagError(msg)
    return path, storage, "mcap" if storage.suffix == ".mcap" else "sqlite3"


def _sqlite_complete(db: Path) -> bool:
    if Path(f"{db}-journal").exists() or Path(f"{db}-wal").exists():
        return False
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
        try:
            (rows,) = con.execute("SELECT count(*) FROM metadata").fetchone()
        finally:
            con.close()
    except sqlite3.Error as exc:
        msg = f"{db} is not a readable sqlite3 bag: {exc}"
        raise NotABagError(msg) from None
    return bool(rows)


class WeldBagReader:
    """A weld bag opened for reading.

    Args:
        path: bag folder (or its ``.mcap`` / ``.db3`` file).
        allow_truncated: read a bag that was not closed, as far as it is complete; otherwise
            such a bag raises :class:`TruncatedBagError`.

    Raises:
        NotABagError: not a bag.
        TruncatedBagError: the bag was not closed and ``allow_truncated`` is false, or nothing
            of it is recoverable.
        UnknownTypeError: a topic's type is neither a ROS 2 Jazzy type nor defined in the bag.
    """

    def __init__(self, path: Path | str, *, allow_truncated: bool = False) -> None:
        """Open the bag, read its topics and metadata, build its typestore."""
        self.path = Path(path)
        self.bag_dir, self.storage_file, self.storage = _locate(self.path)
        info = _read_metadata_yaml(self.bag_dir)
        custom = info.get("custom_data") or {}
        self.custom_data: dict[str, str] = {str(k): str(v) for k, v in custom.items()}
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        self._scan: McapScan | None = None
        self._reader_path: Path = self.storage_file
        #: one rosbags reader for the whole life of this object (opening one parses the
        #: metadata and every topic's QoS again); a nested iteration opens its own
        self._reader: Reader | None = None
        self._reader_busy = False
        msgdefs: dict[str, tuple[str, str]] = {}
        summaries: list[TopicSummary] = []

        if self.storage == "mcap":
            self.complete = self._mcap_complete()
        else:
            self.complete = _sqlite_complete(self.storage_file)
        if not self.complete and not allow_truncated:
            msg = (
                f"{self.path} is truncated (recorder stopped before closing it); "
                "use --allow-truncated to read what was flushed"
            )
            raise TruncatedBagError(msg)

        if self.storage == "mcap" and not self.complete:
            self._scan = scan = scan_mcap(self.storage_file)
            counts: dict[int, int] = {}
            for cid, _, _ in scan.messages:
                counts[cid] = counts.get(cid, 0) + 1
            for cid, (topic, sid, digest) in sorted(scan.channels.items()):
                name, encoding, data = scan.schemas.get(sid, ("", "", ""))
                summaries.append(TopicSummary(topic, name, counts.get(cid, 0), digest))
                if data:
                    msgdefs[name] = (encoding, data)
            if not scan.channels:
                msg = f"{self.path} is truncated before its first complete chunk: nothing to read"
                raise TruncatedBagError(msg)
        else:
            if self.storage == "sqlite3" and not self.complete:
                self._reader_path = self._rolled_back_copy()
            summaries, msgdefs = self._rosbags_topics()
        yaml_hashes = {
            t["topic_metadata"]["name"]: t["topic_metadata"].get("type_description_hash", "")
            for t in info.get("topics_with_message_count", [])
        }
        self.topics: dict[str, TopicSummary] = {
            s.topic: s
            if s.type_hash
            else TopicSummary(s.topic, s.msgtype, s.count, yaml_hashes.get(s.topic, ""))
            for s in summaries
        }
        try:
            self._store = self._build_typestore(msgdefs)
        except BaseException:
            self.close()
            raise
        self._times: tuple[int, int] | None = None

    # -- opening helpers -----------------------------------------------------------------
    def _mcap_complete(self) -> bool:
        with self.storage_file.open("rb") as f:
            head = f.read(8)
            if head != MCAP_MAGIC:
                msg = f"{self.storage_file} is not an MCAP file"
                raise NotABagError(msg)
            f.seek(0, 2)
            if f.tell() < 16 + 9:
                return False
            f.seek(-8, 2)
            return f.read(8) == MCAP_MAGIC

    def _rolled_back_copy(self) -> Path:
        self._tmp = tempfile.TemporaryDirectory(prefix="fpj-bag-")
        copy = Path(self._tmp.name) / self.storage_file.name
        shutil.copy2(self.storage_file, copy)
        journal = Path(f"{self.storage_file}-journal")
        if journal.exists():
            shutil.copy2(journal, Path(f"{copy}-journal"))
        try:
            con = sqlite3.connect(copy)
            con.execute("SELECT count(*) FROM messages").fetchone()  # rolls back the journal
            con.close()
        except sqlite3.Error as exc:
            msg = f"{self.path}: sqlite3 storage not recoverable: {exc}"
            raise TruncatedBagError(msg) from None
        return copy

    def _rosbags_reader(self) -> Reader:
        reader = Reader(self._reader_path)
        try:
            reader.open()
        except (ReaderError, OSError, struct.error, KeyError, ValueError) as exc:
            text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            msg = f"{self.path} cannot be read: {text}"
            raise NotABagError(msg) from None
        except Exception as exc:  # apsw errors of the sqlite3 reader
            text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            msg = f"{self.path} cannot be read: {text}"
            raise NotABagError(msg) from None
        return reader

    def _shared_reader(self) -> Reader:
        """The open rosbags reader of this bag (opened on first use, closed by :meth:`close`)."""
        if self._reader is None:
            self._reader = self._rosbags_reader()
        return self._reader

    def _rosbags_topics(self) -> tuple[list[TopicSummary], dict[str, tuple[str, str]]]:
        reader = self._shared_reader()
        summaries = [
            TopicSummary(c.topic, c.msgtype, c.msgcount, c.digest) for c in reader.connections
        ]
        msgdefs = {
            c.msgtype: (
                "ros2msg" if c.msgdef.format == MessageDefinitionFormat.MSG else "ros2idl",
                c.msgdef.data,
            )
            for c in reader.connections
            if c.msgdef.format != MessageDefinitionFormat.NONE and c.msgdef.data
        }
        if any(not c.msgcount for c in reader.connections) and self.storage == "mcap":
            counts: dict[str, int] = {}
            for conn, _, _ in reader.messages():
                counts[conn.topic] = counts.get(conn.topic, 0) + 1
            summaries = [
                TopicSummary(s.topic, s.msgtype, counts.get(s.topic, 0), s.type_hash)
                for s in summaries
            ]
        return summaries, msgdefs

    def _build_typestore(self, msgdefs: dict[str, tuple[str, str]]) -> Typestore:
        store = new_typestore()
        fallback: Typestore | None = None
        for summary in self.topics.values():
            msgtype = summary.msgtype
            if msgtype in store.fielddefs:
                continue
            encoding, text = msgdefs.get(msgtype, ("", ""))
            if encoding == "ros2msg" and text:
                try:
                    store.register(get_types_from_msg(text, msgtype))
                except TypesysError as exc:
                    first = str(exc).splitlines()[0]
                    msg = (
                        f"{self.path}: invalid definition of {msgtype} on {summary.topic}: {first}"
                    )
                    raise UnknownTypeError(msg) from None
                continue
            fallback = fallback or _fpj_store_or_none()
            if (
                fallback is not None
                and msgtype in fallback.fielddefs
                and (not summary.type_hash or summary.type_hash == fallback.hash_rihs01(msgtype))
            ):
                store.register(
                    get_types_from_msg(
                        fallback.generate_msgdef(msgtype, ros_version=2)[0], msgtype
                    )
                )
                continue
            msg = (
                f"{self.path}: unknown message type {msgtype!r} on {summary.topic} (no definition)"
            )
            raise UnknownTypeError(msg)
        return store

    # -- public API ----------------------------------------------------------------------
    @property
    def weld_id(self) -> str:
        """Weld id from the metadata (empty when not a fpj weld bag)."""
        return self.custom_data.get(KEY_WELD_ID, "")

    @property
    def job(self) -> dict[str, Any] | None:
        """The weld job stored at recording (``custom_data['fpj.job']``), or None."""
        return _json_or_none(self.custom_data.get(KEY_JOB))

    @property
    def outcome(self) -> dict[str, Any] | None:
        """The weld outcome stored at closing (``custom_data['fpj.outcome']``), or None."""
        return _json_or_none(self.custom_data.get(KEY_OUTCOME))

    @property
    def closed_by_recorder(self) -> bool:
        """The fpj writer closed the bag normally (``custom_data['fpj.complete']``)."""
        return self.custom_data.get(KEY_COMPLETE) == "true"

    @property
    def message_count(self) -> int:
        """Number of (recoverable) messages."""
        return sum(s.count for s in self.topics.values())

    @property
    def typestore(self) -> Typestore:
        """Typestore with every type of this bag."""
        return self._store

    def time_range_ns(self) -> tuple[int, int]:
        """(first, last) log time in ns; (0, 0) for an empty bag."""
        if self._times is None:
            first, last = None, None
            for message in self.messages():
                first = message.log_time_ns if first is None else first
                last = message.log_time_ns
            self._times = (first or 0, last or 0)
        return self._times

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Messages (raw bytes) in log-time order, optionally only of some topics."""
        wanted = None if topics is None else set(topics)
        if self._scan is not None:
            scan = self._scan
            chan = {
                cid: (topic, scan.schemas.get(sid, ("",))[0])
                for cid, (topic, sid, _) in scan.channels.items()
            }
            rows = [
                BagMessage(chan[cid][0], chan[cid][1], t, data)
                for cid, t, data in scan.messages
                if cid in chan and (wanted is None or chan[cid][0] in wanted)
            ]
            rows.sort(key=lambda m: m.log_time_ns)
            yield from rows
            return
        nested = self._reader_busy
        reader = self._rosbags_reader() if nested else self._shared_reader()
        self._reader_busy = True
        try:
            conns = [c for c in reader.connections if wanted is None or c.topic in wanted]
            if not conns:
                return
            for conn, t, data in reader.messages(connections=conns):
                yield BagMessage(conn.topic, conn.msgtype, t, bytes(data))
        finally:
            if nested:
                reader.close()
            else:
                self._reader_busy = False

    def decode(self, message: BagMessage) -> Any:
        """Deserialize a message with the bag's typestore."""
        try:
            return self._store.deserialize_cdr(message.data, message.msgtype)
        except Exception as exc:
            msg = f"{self.path}: cannot decode a {message.msgtype} on {message.topic}: {exc}"
            raise UnknownTypeError(msg) from None

    def decoded(self, topic: str) -> Iterator[tuple[int, Any]]:
        """(log time ns, decoded message) of one topic."""
        for message in self.messages([topic]):
            yield message.log_time_ns, self.decode(message)

    def decoded_topics(self, topics: Iterable[str]) -> dict[str, list[tuple[int, Any]]]:
        """(log time ns, decoded message) per topic, of several topics in one pass over the bag.

        Each topic's list is in the order :meth:`decoded` gives; a topic without messages maps
        to an empty list.
        """
        wanted = list(dict.fromkeys(topics))
        out: dict[str, list[tuple[int, Any]]] = {topic: [] for topic in wanted}
        for message in self.messages(wanted):
            out[message.topic].append((message.log_time_ns, self.decode(message)))
        return out

    def close(self) -> None:
        """Close the bag's reader and remove temporary files (the rolled-back sqlite3 copy)."""
        if self._reader is not None:
            self._reader.close()
            self._reader = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self) -> WeldBagReader:
        """Context manager."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Clean up."""
        self.close()


def _fpj_store_or_none() -> Typestore | None:
    try:
        return fpj_typestore()
    except UnknownTypeError:
        return None


def _json_or_none(text: str | None) -> dict[str, Any] | None:
    if not text:
        return None
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        return None
    return value if isinstance(value, dict) else None

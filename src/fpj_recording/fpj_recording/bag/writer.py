"""Writing one rosbag2 bag per weld with ``rosbags.rosbag2.Writer``.

Layout (see ``docs/recording.md``): ``<output_dir>/<weld_id>_<UTC start>/`` with
``metadata.yaml`` and one storage file (``.mcap`` by default, ``.db3`` for sqlite3), rosbag2
format version 9, every connection with its message definition and RIHS01 type hash. The weld
job and the outcome are stored as JSON in the metadata ``custom_data`` (``fpj.job``,
``fpj.outcome``); the WeldStatus topic carries the job too.

Crash guarantee: the writer flushes at least every ``flush_interval_s`` (log time or wall time)
and whenever the pending data exceeds ``chunk_max_bytes``. A flush closes the pending MCAP chunk
(or commits the sqlite3 transaction) and hands it to the OS, and ``metadata.yaml`` (with the job)
is written when the bag is opened. After a SIGKILL of the writing process every message of every
flushed chunk / commit is recoverable with ``fpj_recording.bag.reader`` (``allow_truncated=True``);
only the unflushed tail is lost. With ``fsync=True`` the same holds after a power loss.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import sqlite3
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from enum import StrEnum
from io import BytesIO, StringIO
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final, Self

from rosbags.interfaces import (
    ConnectionExtRosbag2,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string
from ruamel.yaml import YAML

from .errors import BagConfigError, BagExistsError, BagWriteError, UnknownTypeError
from .typestore import fpj_typestore, message_definition, type_hash

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence
    from types import TracebackType

    from rosbags.interfaces import Connection
    from rosbags.typesys.store import Typestore

#: rosbag2 format version written
BAG_VERSION: Final = 9
#: custom_data keys
KEY_FORMAT = "fpj.format"
KEY_WELD_ID = "fpj.weld_id"
KEY_STARTED_UTC = "fpj.started_utc"
KEY_JOB = "fpj.job"
KEY_OUTCOME = "fpj.outcome"
KEY_COMPLETE = "fpj.complete"
KEY_ERROR = "fpj.error"
FORMAT_NAME = "fpj-weld-bag/1"

_SAFE_NAME = re.compile(r"[^A-Za-z0-9_.-]+")


class Storage(StrEnum):
    """Storage plugin of a weld bag."""

    MCAP = "mcap"
    SQLITE3 = "sqlite3"


@dataclass(frozen=True)
class WeldBagConfig:
    """Where and how weld bags are written.

    Attributes:
        output_dir: folder that receives one bag folder per weld (created when missing).
        storage: ``"mcap"`` (default) or ``"sqlite3"``.
        flush_interval_s: longest log time (sim s) or wall time (s) between two flushes; the
            most that a SIGKILL of the recorder loses.
        chunk_max_bytes: MCAP: a chunk is closed and flushed when it grows beyond this size.
        fsync: also ``fsync`` at every flush (survives power loss, costs disk latency).
    """

    output_dir: Path
    storage: Storage = Storage.MCAP
    flush_interval_s: float = 0.25
    chunk_max_bytes: int = 256 * 1024
    fsync: bool = False

    def __post_init__(self) -> None:
        """Validate and normalise the fields."""
        object.__setattr__(self, "output_dir", Path(self.output_dir))
        try:
            object.__setattr__(self, "storage", Storage(self.storage))
        except ValueError:
            msg = f"storage must be one of {[s.value for s in Storage]}, got {self.storage!r}"
            raise BagConfigError(msg) from None
        if not (math.isfinite(self.flush_interval_s) and self.flush_interval_s > 0.0):
            msg = f"flush_interval_s must be finite and > 0, got {self.flush_interval_s}"
            raise BagConfigError(msg)
        if self.chunk_max_bytes < 1024:
            msg = f"chunk_max_bytes must be >= 1024, got {self.chunk_max_bytes}"
            raise BagConfigError(msg)


def bag_name(weld_id: str, started: datetime) -> str:
    """Folder name of a weld bag: ``<weld_id>_<UTC start, YYYYmmddTHHMMSS.mmmZ>``.

    Characters outside ``[A-Za-z0-9_.-]`` in the weld id become ``-``; an empty id gives
    ``weld``.
    """
    safe_id = _SAFE_NAME.sub("-", weld_id).strip("-.") or "weld"
    utc = started.astimezone(UTC)
    return f"{safe_id}_{utc:%Y%m%dT%H%M%S}.{utc.microsecond // 1000:03d}Z"


def reliable_qos(depth: int, *, transient_local: bool = False) -> Qos:
    """A reliable keep-last QoS profile as stored in the bag's ``offered_qos_profiles``."""
    zero = QosTime(0, 0)
    return Qos(
        QosHistory.KEEP_LAST,
        depth,
        QosReliability.RELIABLE,
        QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


class _McapStorage(McapWriter):
    """rosbags' MCAP storage, plus ``topic_type_hash`` in the channel metadata (as rosbag2)."""

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        """Add a channel with ``offered_qos_profiles`` and ``topic_type_hash``."""
        metadata = BytesIO()
        for key, value in (
            ("offered_qos_profiles", offered_qos_profiles),
            ("topic_type_hash", connection.digest),
        ):
            write_string(metadata, key)
            write_string(metadata, value)
        self.channels.append(
            Channel(
                connection.id,
                connection.msgtype,
                connection.topic,
                "cdr",
                metadata.getvalue(),
            )
        )
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, self.channels[-1], self.schemas)


def _offered_qos(connection: Connection) -> list[Qos]:
    """The offered QoS profiles of a rosbag2 connection (none for another bag format)."""
    ext = connection.ext
    return list(ext.offered_qos_profiles) if isinstance(ext, ConnectionExtRosbag2) else []


def _os_error_text(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.errno is not None:
        return f"{os.strerror(exc.errno)} (errno {exc.errno})"
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


@dataclass
class _FlushState:
    last_log_ns: int | None = None
    last_wall_s: float = field(default_factory=time.monotonic)


class WeldBagWriter:
    """One weld bag: open, add topics, write raw CDR messages, close with the outcome.

    Use as a context manager or call :meth:`open` and :meth:`close`. After a write error
    (disk full, file size limit) the writer is *failed*: every further :meth:`write` raises
    :class:`BagWriteError` at once, and :meth:`close` leaves the bag as a truncated bag whose
    flushed part is recoverable; nothing already flushed is rewritten.

    Args:
        config: output folder and storage settings.
        weld_id: the weld id (names the bag).
        job: the weld job (JSON-serialisable mapping), stored in ``custom_data``.
        started: wall-clock start of the weld (names the bag); default now.
        typestore: typestore with the message definitions; default :func:`fpj_typestore`.
    """

    def __init__(
        self,
        config: WeldBagConfig,
        *,
        weld_id: str,
        job: Mapping[str, Any] | None = None,
        started: datetime | None = None,
        typestore: Typestore | None = None,
    ) -> None:
        """Prepare the writer (nothing is created before :meth:`open`)."""
        self.config = config
        self.weld_id = weld_id
        self.started = started or datetime.now(UTC)
        self.path = config.output_dir / bag_name(weld_id, self.started)
        self._store = typestore or fpj_typestore()
        self._writer: Writer | None = None
        self._connections: dict[str, Connection] = {}
        self.counts: dict[str, int] = {}
        self.failed: str | None = None
        self._flush = _FlushState()
        self._custom: dict[str, str] = {
            KEY_FORMAT: FORMAT_NAME,
            KEY_WELD_ID: weld_id,
            KEY_STARTED_UTC: self.started.astimezone(UTC).isoformat(),
            KEY_JOB: json.dumps(dict(job or {}), allow_nan=True, sort_keys=True),
            KEY_COMPLETE: "false",
        }

    # -- lifecycle -----------------------------------------------------------------------
    def open(self) -> Self:
        """Create the bag folder and storage file and write the provisional ``metadata.yaml``.

        Raises:
            BagExistsError: the bag folder exists already (it is left untouched).
            BagWriteError: the output folder cannot be created or written.
        """
        try:
            exists = self.path.exists()
        except OSError as exc:  # e.g. ENAMETOOLONG
            msg = f"cannot create bag {self.path}: {_os_error_text(exc)}"
            raise BagWriteError(msg) from None
        if exists:
            msg = f"bag {self.path} exists already, not overwriting"
            raise BagExistsError(msg)
        plugin = (
            StoragePlugin.MCAP if self.config.storage is Storage.MCAP else (StoragePlugin.SQLITE3)
        )
        writer = Writer(self.path, version=BAG_VERSION, storage_plugin=plugin)
        writer.STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _McapStorage}
        try:
            writer.open()
        except WriterError:
            msg = f"bag {self.path} exists already, not overwriting"
            raise BagExistsError(msg) from None
        except (OSError, sqlite3.Error) as exc:
            msg = f"cannot create bag {self.path}: {_os_error_text(exc)}"
            raise BagWriteError(msg) from None
        self._writer = writer
        for key, value in self._custom.items():
            writer.set_custom_data(key, value)
        try:
            self._write_metadata_yaml()
            self._flush_storage()
        except (OSError, sqlite3.Error) as exc:
            writer.abort()
            self._writer = None
            msg = f"cannot write bag {self.path}: {_os_error_text(exc)}"
            raise BagWriteError(msg) from None
        return self

    def __enter__(self) -> Self:
        """Open the bag."""
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Close the bag (also after an exception: what was written stays readable)."""
        if self._writer is not None:
            self.close()

    @property
    def is_open(self) -> bool:
        """The bag is open for writing."""
        return self._writer is not None

    # -- content -------------------------------------------------------------------------
    def add_topic(self, topic: str, msgtype: str, *, qos: Sequence[Qos] = ()) -> None:
        """Register a topic (idempotent for the same type).

        Raises:
            UnknownTypeError: ``msgtype`` is not in the typestore, or the topic is already
                registered with another type.
            BagWriteError: the bag is not open.
        """
        writer = self._require_open()
        if (conn := self._connections.get(topic)) is not None:
            if conn.msgtype != msgtype:
                msg = f"topic {topic} is recorded as {conn.msgtype}, not {msgtype}"
                raise UnknownTypeError(msg)
            return
        msgdef = message_definition(msgtype, store=self._store)
        rihs01 = type_hash(msgtype, store=self._store)
        self._connections[topic] = writer.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=rihs01, offered_qos_profiles=list(qos)
        )
        self.counts[topic] = 0

    @property
    def topics(self) -> dict[str, str]:
        """Registered topics and their types."""
        return {topic: conn.msgtype for topic, conn in self._connections.items()}

    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        """Write one message's serialized CDR bytes as received (no re-serialization).

        Args:
            topic: a topic registered with :meth:`add_topic`.
            log_time_ns: log time (node clock: sim time), ns.
            data: serialized message (CDR with encapsulation header).

        Raises:
            BagWriteError: bag not open, failed before, or the write failed now.
            UnknownTypeError: topic not registered.
        """
        writer = self._require_open()
        if self.failed is not None:
            msg = f"bag {self.path} failed before ({self.failed}); message on {topic} dropped"
            raise BagWriteError(msg)
        conn = self._connections.get(topic)
        if conn is None:
            msg = f"topic {topic} is not registered in bag {self.path}"
            raise UnknownTypeError(msg)
        try:
            writer.write(conn, int(log_time_ns), data)
            self.counts[topic] += 1
            if self._flush_due(int(log_time_ns)):
                self._flush_storage()
        except (OSError, sqlite3.Error) as exc:
            self._fail(exc)

    def flush(self) -> None:
        """Close the pending chunk / commit now and hand it to the OS (crash-safe point).

        Raises:
            BagWriteError: the bag is not open or failed, or the flush failed.
        """
        self._require_open()
        if self.failed is not None:
            msg = f"bag {self.path} failed before ({self.failed})"
            raise BagWriteError(msg)
        try:
            self._flush_storage()
        except (OSError, sqlite3.Error) as exc:
            self._fail(exc)

    def set_job(self, job: Mapping[str, Any]) -> None:
        """Replace the stored weld job (e.g. once the machine's WeldStatus shows it)."""
        self._set_custom(KEY_JOB, json.dumps(dict(job), allow_nan=True, sort_keys=True))

    def close(self, *, outcome: Mapping[str, Any] | None = None) -> Path:
        """Finish the bag: index, summary and final ``metadata.yaml`` (with the outcome).

        After a failure the bag is left as a truncated bag (flushed part recoverable) and
        :class:`BagWriteError` is raised.

        Returns:
            the bag folder.
        """
        writer = self._require_open()
        if outcome is not None:
            self._set_custom(
                KEY_OUTCOME, json.dumps(dict(outcome), allow_nan=True, sort_keys=True)
            )
        if self.failed is None:
            self._set_custom(KEY_COMPLETE, "true")
            try:
                writer.close()
            except (OSError, sqlite3.Error) as exc:
                self.failed = _os_error_text(exc)
            else:
                self._writer = None
                return self.path
        self._writer = None
        self._custom[KEY_COMPLETE] = "false"
        self._custom[KEY_ERROR] = self.failed
        with contextlib.suppress(OSError, sqlite3.Error):
            writer.abort()
        with contextlib.suppress(OSError):  # else the provisional metadata.yaml stays
            self._write_metadata_yaml()
        msg = f"bag {self.path} left truncated: {self.failed}"
        raise BagWriteError(msg)

    # -- internals -----------------------------------------------------------------------
    def _require_open(self) -> Writer:
        if self._writer is None:
            msg = f"bag {self.path} is not open"
            raise BagWriteError(msg)
        return self._writer

    def _set_custom(self, key: str, value: str) -> None:
        self._custom[key] = value
        if self._writer is not None:
            self._writer.set_custom_data(key, value)

    def _fail(self, exc: BaseException) -> None:
        self.failed = _os_error_text(exc)
        msg = f"cannot write bag {self.path}: {self.failed}"
        raise BagWriteError(msg) from None

    def _flush_due(self, log_time_ns: int) -> bool:
        state = self._flush
        if state.last_log_ns is None:
            state.last_log_ns = log_time_ns
        interval_ns = self.config.flush_interval_s * 1e9
        if log_time_ns - state.last_log_ns >= interval_ns:
            return True
        if time.monotonic() - state.last_wall_s >= self.config.flush_interval_s:
            return True
        storage = self._writer.storage if self._writer else None
        chunk = getattr(storage, "chunk", None)
        return chunk is not None and chunk.bio.tell() >= self.config.chunk_max_bytes

    def _flush_storage(self) -> None:
        """Close the pending MCAP chunk (or commit sqlite3) and hand it to the OS.

        Uses the storage objects of ``rosbags.rosbag2`` (``McapWriter.close_chunk`` / ``bio``,
        ``Sqlite3Writer.conn``), checked for presence: rosbags has no public flush.
        """
        writer = self._require_open()
        storage = writer.storage
        if (conn := getattr(storage, "conn", None)) is not None:
            conn.commit()
        else:
            if not isinstance(storage, McapWriter) or not hasattr(storage, "close_chunk"):
                msg = "this rosbags version offers no chunk flush; pin rosbags 0.11"
                raise BagConfigError(msg)
            if storage.chunk.bio.tell():
                storage.close_chunk()
            storage.bio.flush()
            if self.config.fsync:
                os.fsync(storage.bio.fileno())
        if self._writer is not None and self._writer.max_timestamp:
            self._flush.last_log_ns = self._writer.max_timestamp
        self._flush.last_wall_s = time.monotonic()

    def _write_metadata_yaml(self) -> None:
        """Write ``metadata.yaml`` atomically (tmp + rename) from the current state."""
        writer = self._writer
        suffix = ".mcap" if self.config.storage is Storage.MCAP else ".db3"
        storage_file = f"{self.path.name}{suffix}"
        counts = self.counts
        conns = list(self._connections.values())
        start = writer.min_timestamp if writer and writer.max_timestamp else 0
        duration = max(0, (writer.max_timestamp - start) if writer else 0)
        total = sum(counts.values())
        info = {
            "version": BAG_VERSION,
            "storage_identifier": self.config.storage.value,
            "relative_file_paths": [storage_file],
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": c.topic,
                        "type": c.msgtype,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": dump_qos_v9(_offered_qos(c)),
                        "type_description_hash": c.digest,
                    },
                    "message_count": counts[c.topic],
                }
                for c in conns
            ],
            "compression_format": "",
            "compression_mode": "",
            "files": [
                {
                    "path": storage_file,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": total,
                }
            ],
            "custom_data": dict(self._custom),
            "ros_distro": "rosbags",
        }
        yaml = YAML(typ="safe")
        yaml.default_flow_style = False
        text = StringIO()
        yaml.dump({"rosbag2_bagfile_information": info}, text)
        meta = self.path / "metadata.yaml"
        tmp = meta.with_suffix(".yaml.tmp")
        tmp.write_text(text.getvalue(), "utf8")
        tmp.replace(meta)

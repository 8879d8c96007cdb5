"""A weld's messages kept in memory: what its bag would hold, for studies that keep no bag.

:class:`MemoryWeldLog` answers the part of :class:`~.reader.WeldBagReader` that
:func:`~.analysis.load_weld_series` reads (``topics``, ``decoded``, ``decoded_topics``, ``job``,
``weld_id``, ``complete``, ``path``), from messages handed to :meth:`MemoryWeldLog.add` in the
order they were published. A ``--no-bags`` study gives it the machine's sensor, axis and status
messages as the in-process graph publishes them, so its KPIs come from the same messages a
bag would have recorded, without a recorder or a file.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

from fpj_common import topics
from fpj_common.messages import message_dict
from fpj_common.phases import FINISHED

from .reader import TopicSummary
from .typestore import WELD_TOPIC_TYPES


class MemoryWeldLog:
    """The messages of one weld, from its start to its DONE / ABORTED status."""

    def __init__(self, weld_id: str) -> None:
        """An empty log of weld ``weld_id`` (messages of other welds are ignored)."""
        self.weld_id = weld_id
        self.path = f"memory:{weld_id}"
        self.job: dict[str, Any] | None = None
        #: True once the weld's DONE / ABORTED status is in the log
        self.complete = False
        self._messages: dict[str, list[tuple[int, Any]]] = {}

    def add(self, topic: str, log_time_ns: int, msg: Any) -> None:
        """Append a published message (nothing after the weld's terminal status)."""
        if self.complete or topic not in WELD_TOPIC_TYPES:
            return
        if topic == topics.WELD_STATUS:
            if msg.weld_id != self.weld_id:
                return
            if self.job is None:
                self.job = message_dict(msg.job)
            self.complete = msg.phase in FINISHED
        self._messages.setdefault(topic, []).append((log_time_ns, msg))

    @property
    def topics(self) -> dict[str, TopicSummary]:
        """Topic → summary (type, count) of the topics with messages."""
        return {
            topic: TopicSummary(topic, WELD_TOPIC_TYPES[topic], len(items), "")
            for topic, items in self._messages.items()
        }

    def decoded(self, topic: str) -> Iterator[tuple[int, Any]]:
        """(log time ns, message) of ``topic`` in publishing order."""
        yield from self._messages.get(topic, ())

    def decoded_topics(self, topics: Iterable[str]) -> dict[str, list[tuple[int, Any]]]:
        """(log time ns, message) per topic in publishing order (an empty list if none)."""
        return {topic: list(self._messages.get(topic, ())) for topic in dict.fromkeys(topics)}

    @property
    def message_count(self) -> int:
        """Messages in the log."""
        return sum(len(items) for items in self._messages.values())

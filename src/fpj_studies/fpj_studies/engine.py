"""The weld engine: welds as tasks on a Dask distributed cluster, one ROS domain per worker.

Every way fpj runs welds in parallel (the Tables 4–6 campaign, the Monte Carlo study, the
benchmark) goes through :class:`WeldEngine`:

- By default it starts a local cluster with one worker process per core (one thread each, so a
  worker runs one weld at a time), listening on 127.0.0.1 only and without a dashboard, and
  stops it when it closes. ``scheduler="tcp://host:8786"`` uses an existing cluster instead.
- A task is a plain function called as ``fn(*args, domain_id=d)``. ``d`` is the ROS domain of the
  worker process: the first free domain of ``domains`` on that machine, held by an exclusive
  ``flock`` on a file in the temporary folder for the process's life. The lock goes with the
  process (also on SIGKILL), so a restarted worker takes a free domain again and two live
  workers on one machine never share one.
- Dask re-runs the task of a worker that died on another worker (``allowed_failures`` times,
  then the study stops with an error). Each task logs an event when it starts; a task that
  started more than once was retried, and :class:`EngineRun` says which.
- Results come back as they finish (``on_result``), so a caller can write each one down at once.
"""

from __future__ import annotations

import fcntl
import logging
import os
import tempfile
import time
import warnings
from collections import Counter
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fpj_studies.errors import EngineError

#: topic of the per-task start events on the scheduler
START_TOPIC = "fpj-weld-start"
#: how often the scheduler re-runs a task whose worker died before it gives up
ALLOWED_FAILURES = 3


def default_domains() -> tuple[int, int]:
    """Worker domains ``base+1 .. base+9`` of this shell's ``ROS_DOMAIN_ID`` (``base``)."""
    base = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    return (base + 1, base + 9)


def parse_domains(text: str) -> tuple[int, int]:
    """``"59-67"`` (or one number) as an inclusive range of ROS domains within 0..232.

    Raises:
        EngineError: the text is not a range of valid domains.
    """
    parts = text.split("-")
    try:
        low, high = (int(parts[0]), int(parts[-1])) if len(parts) <= 2 else (-1, -1)
    except ValueError:
        low = high = -1
    if not (0 <= low <= high <= 232):
        msg = f"domains must be LOW-HIGH within 0..232, got {text!r}"
        raise EngineError(msg)
    return (low, high)


_held: dict[str, Any] = {}


def worker_domain(domains: tuple[int, int]) -> int:
    """The ROS domain of this process: the first of ``domains`` no live process holds here.

    The first call takes an exclusive lock on ``<tmp>/fpj-domains/<d>.lock``; later calls in the
    same process return the same domain.

    Raises:
        EngineError: every domain of the range is held by another process.
    """
    key = f"{domains[0]}-{domains[1]}"
    if key in _held:
        return int(_held[key][0])
    folder = Path(tempfile.gettempdir()) / "fpj-domains"
    folder.mkdir(exist_ok=True)
    for domain in range(domains[0], domains[1] + 1):
        handle = (folder / f"{domain}.lock").open("a")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _held[key] = (domain, handle)
        return domain
    msg = f"every ROS domain of {domains[0]}-{domains[1]} is in use on this machine"
    raise EngineError(msg)


def _log_start(key: str) -> None:
    try:
        from distributed import get_worker

        get_worker().log_event(START_TOPIC, {"key": key, "pid": os.getpid()})
    except (ImportError, ValueError):
        pass  # not on a Dask worker (run in-process)


def run_task(
    fn: Callable[..., Any], key: str, args: tuple[Any, ...], domains: tuple[int, int]
) -> tuple[Any, float]:
    """Run one task on a worker: log its start, give it the worker's domain, time it.

    Returns:
        (the task's result, its wall time in the task, s).
    """
    _log_start(key)
    domain = worker_domain(domains)
    t0 = time.monotonic()
    result = fn(*args, domain_id=domain)
    return result, time.monotonic() - t0


@dataclass(frozen=True)
class EngineOptions:
    """Where and how the engine runs welds.

    Attributes:
        workers: local worker processes (``None``: one per core); ignored with ``scheduler``.
        scheduler: address of an existing Dask scheduler (``None``: a local cluster).
        domains: inclusive range of ROS domains the workers take theirs from.
        memory_limit: memory limit per local worker (Dask's format, e.g. ``"4GiB"``).
    """

    workers: int | None = None
    scheduler: str | None = None
    domains: tuple[int, int] = field(default_factory=default_domains)
    memory_limit: str = "6GiB"

    def __post_init__(self) -> None:
        if self.workers is not None and self.workers < 1:
            msg = f"workers must be >= 1, got {self.workers}"
            raise EngineError(msg)
        span = self.domains[1] - self.domains[0] + 1
        if self.scheduler is None and self.local_workers > span:
            msg = f"{self.local_workers} workers need as many domains, {self.domains} has {span}"
            raise EngineError(msg)

    @property
    def local_workers(self) -> int:
        """Worker processes of a local cluster."""
        return self.workers or os.cpu_count() or 1


@dataclass
class EngineRun:
    """What one :meth:`WeldEngine.run` did.

    Attributes:
        done: tasks whose result came back.
        retried: keys of the tasks that started more than once (a worker died under them).
        wall_time_s: wall time of the run, s.
        task_time_s: wall time of the tasks inside the workers (their own timing), s.
    """

    done: int = 0
    retried: list[str] = field(default_factory=list)
    wall_time_s: float = 0.0
    task_time_s: float = 0.0


class WeldEngine:
    """A Dask client on a local or existing cluster that runs weld tasks."""

    def __init__(self, options: EngineOptions | None = None) -> None:
        """Start the local cluster (or connect to ``options.scheduler``)."""
        import dask
        from distributed import Client, LocalCluster

        self.options = options or EngineOptions()
        self.cluster = None
        t0 = time.monotonic()
        with (
            dask.config.set(
                {
                    "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                    "distributed.worker.daemon": False,
                    # the statistical profiler samples the weld's thread every 10 ms under
                    # the GIL: without it a weld on a worker runs as fast as in-process
                    "distributed.worker.profile.enabled": False,
                }
            ),
            warnings.catch_warnings(),
        ):
            # the scheduler's HTTP endpoint (no dashboard) moves off a busy 8787 by itself
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            try:
                if self.options.scheduler:
                    self.client = Client(self.options.scheduler, timeout=30)
                else:
                    self.cluster = LocalCluster(
                        n_workers=self.options.local_workers,
                        threads_per_worker=1,
                        processes=True,
                        host="127.0.0.1",
                        dashboard_address=None,
                        memory_limit=self.options.memory_limit,
                        silence_logs=logging.ERROR,
                    )
                    self.client = Client(self.cluster)
            except OSError as exc:
                where = self.options.scheduler or "a local cluster"
                msg = f"cannot start or reach {where}: {exc}"
                raise EngineError(msg) from None
        self.startup_s = time.monotonic() - t0
        #: keys that were retried in the last :meth:`run` (also when it was interrupted)
        self.last_retried: list[str] = []

    def __enter__(self) -> WeldEngine:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the client and, when the engine started it, the local cluster."""
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    @property
    def worker_pids(self) -> list[int]:
        """Process ids of the workers (for tests that kill one)."""
        pids = self.client.run(os.getpid)
        return sorted(int(p) for p in pids.values())

    def run(
        self,
        fn: Callable[..., Any],
        tasks: Iterable[tuple[str, tuple[Any, ...]]],
        on_result: Callable[[str, Any, float], None],
    ) -> EngineRun:
        """Run ``fn(*args, domain_id=d)`` for every ``(key, args)``; results as they finish.

        ``on_result(key, result, task_wall_s)`` is called in this process for each one. On
        ``KeyboardInterrupt`` the pending tasks are cancelled and the interrupt goes on.

        Raises:
            EngineError: a task failed (its exception), or its workers died too often.
        """
        from distributed import as_completed
        from distributed.client import FutureCancelledError
        from distributed.scheduler import KilledWorker

        run = EngineRun()
        t0 = time.monotonic()
        keys: dict[Hashable, str] = {}
        futures = []
        for key, args in tasks:
            future = self.client.submit(
                run_task, fn, key, args, self.options.domains, key=f"fpj-{key}", pure=False
            )
            keys[future.key] = key
            futures.append(future)
        try:
            for future in as_completed(futures):
                try:
                    result, task_s = future.result()
                except KilledWorker:
                    msg = f"weld {keys[future.key]}: its worker died {ALLOWED_FAILURES} times"
                    raise EngineError(msg) from None
                except FutureCancelledError:
                    msg = f"weld {keys[future.key]} was cancelled (the cluster went away?)"
                    raise EngineError(msg) from None
                run.done += 1
                run.task_time_s += task_s
                on_result(keys[future.key], result, task_s)
                future.release()
        except BaseException:
            self.client.cancel(futures)
            raise
        finally:
            run.wall_time_s = time.monotonic() - t0
            run.retried = self.last_retried = self._retried(set(keys.values()))
        return run

    def _retried(self, keys: set[str]) -> list[str]:
        """Keys that started more than once, from the start events on the scheduler."""
        try:
            events = self.client.get_events(START_TOPIC)
        except (OSError, TimeoutError):
            return []
        starts = Counter(msg["key"] for _, msg in events if msg.get("key") in keys)
        return sorted(k for k, n in starts.items() if n > 1)

    def map_ordered(
        self, fn: Callable[..., Any], tasks: Sequence[tuple[str, tuple[Any, ...]]]
    ) -> tuple[list[Any], EngineRun]:
        """Run every task, return the results in the order of ``tasks``."""
        results: dict[str, Any] = {}
        run = self.run(fn, tasks, lambda key, result, _s: results.__setitem__(key, result))
        return [results[key] for key, _ in tasks], run

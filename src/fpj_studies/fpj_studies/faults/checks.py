"""Pure checks of the fault campaign on raw and decoded messages (no ROS needed).

Commands against the machine limits, recorded bytes against observed ones, the feed window
and the peaks of the measured signals in it.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from fpj_common.machine_profile import MachineProfile
from fpj_common.phases import FINISHED, WeldPhase
from fpj_studies.faults.model import CYCLE, EPS, LIMITS, TICK_S


def stamp_ns(data: bytes) -> int:
    """Header stamp of a raw CDR message that starts with ``std_msgs/Header``."""
    sec = int.from_bytes(data[4:8], "little", signed=True)
    nanosec = int.from_bytes(data[8:12], "little")
    return sec * 1_000_000_000 + nanosec


def padded_cdr(data: bytes) -> bytes:
    """A serialized message as it travels over UDP: zero-padded to a multiple of 4 bytes.

    Fast DDS pads an RTPS payload whose length is not a multiple of 4 (a message that ends
    with a string, e.g. ``MpcDiagnostics.model``) with zeros on its UDP path, not in-process
    or over shared memory; deserializers ignore the padding. Comparing padded bytes compares
    the messages.
    """
    return data + b"\x00" * (-len(data) % 4)


def lost_messages(
    observed: Iterable[tuple[str, bytes]],
    recorded: Iterable[tuple[str, bytes]],
    window_ns: tuple[int, int],
) -> Counter[str]:
    """Per topic, messages seen by the observer stamped inside ``window_ns`` but not in the bag.

    Messages are compared by their bytes (a multiset; :func:`padded_cdr`, so the transport's
    padding does not count), so a message that is recorded with other content counts as lost
    too.
    """
    lo, hi = window_ns
    bag = Counter((topic, padded_cdr(data)) for topic, data in recorded)
    lost: Counter[str] = Counter()
    for topic, raw in observed:
        if not lo <= stamp_ns(raw) <= hi:
            continue
        data = padded_cdr(raw)
        if bag[(topic, data)] > 0:
            bag[(topic, data)] -= 1
        else:
            lost[topic] += 1
    return lost


def stamp_s(msg: Any) -> float:
    """Header stamp of a decoded message, s."""
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def command_violations(
    spindle: Sequence[Any],
    plunge: Sequence[Any],
    axis: Sequence[Any],
    limits: MachineProfile = LIMITS,
    *,
    tick_s: float = TICK_S,
    retract_rate_mm_s: float = CYCLE.retract_rate_mm_s,
) -> list[str]:
    """Commands and applied axis states (decoded messages) outside the machine ``limits``.

    A plunge command must also lie within ``plunge_rate_max · tick`` of the depth the machine
    reported at the command's stamp (the last ``AxisState`` not later than it).
    """
    out: list[str] = []
    top = limits.spindle_acceleration_max_rpm_s
    for cmd in spindle:
        t = stamp_s(cmd)
        if cmd.mode == 1:
            a = cmd.acceleration_rpm_s
            if not (math.isfinite(a) and abs(a) <= top + EPS):
                out.append(f"spindle acceleration {a:g} 1/min/s at {t:.2f} s")
        elif cmd.mode == 0:
            n = cmd.speed_rpm
            if not (math.isfinite(n) and -EPS <= n <= limits.spindle_speed_max_rpm + EPS):
                out.append(f"spindle speed {n:g} 1/min at {t:.2f} s")
        else:
            out.append(f"spindle mode {cmd.mode} at {t:.2f} s")
    axis_t = np.array([stamp_s(a) for a in axis])
    step = limits.plunge_rate_max_mm_s * tick_s
    for cmd in plunge:
        t, depth = stamp_s(cmd), cmd.depth_mm
        if not (math.isfinite(depth) and limits.depth_min_mm <= depth <= limits.depth_max_mm):
            out.append(f"plunge depth {depth:g} mm at {t:.2f} s")
            continue
        k = int(np.searchsorted(axis_t, t + 1e-9)) - 1
        if k >= 0 and abs(depth - axis[k].plunge_depth_mm) > step + EPS:
            now = axis[k].plunge_depth_mm
            out.append(f"plunge step {depth - now:+.3f} mm (> {step:g}) at {t:.2f} s")
    for state in axis:
        t = stamp_s(state)
        rate_top = (
            limits.plunge_rate_max_mm_s
            if state.phase in (WeldPhase.PLUNGE, WeldPhase.FEED)
            else retract_rate_mm_s
        )
        checks = (
            ("speed", state.spindle_speed_rpm, -EPS, limits.spindle_speed_max_rpm + EPS),
            ("acceleration", state.spindle_acceleration_rpm_s, -top - EPS, top + EPS),
            ("depth", state.plunge_depth_mm, limits.depth_min_mm - EPS, limits.depth_max_mm + EPS),
            ("plunge rate", state.plunge_rate_mm_s, -rate_top - EPS, rate_top + EPS),
        )
        for name, value, lo, hi in checks:
            if not (math.isfinite(value) and lo <= value <= hi):
                out.append(f"applied {name} {value:g} at {t:.2f} s")
    return out


def revolution_mean(values: np.ndarray, samples: int) -> np.ndarray:
    """Moving mean of ``values`` over ``samples`` (``values`` itself if it is shorter)."""
    if len(values) < samples or samples < 1:
        return values
    kernel = np.ones(samples) / samples
    return np.convolve(values, kernel, mode="valid")


def short_reason(reason: str) -> str:
    """A diagnostics reason without its numbers (to group them)."""
    return re.sub(r"\s*\([^)]*\)", "", re.sub(r"-?\d+(\.\d+)?(e[-+]?\d+)?", "#", reason))


def feed_window(statuses: Sequence[Any], end_s: float) -> tuple[float, float]:
    """Sim time of the feed from the ``WeldStatus`` messages, s (to ``end_s`` if it never ends)."""
    start = next((stamp_s(s) for s in statuses if s.phase == WeldPhase.FEED), math.inf)
    end = next((stamp_s(s) for s in statuses if s.phase in (WeldPhase.WITHDRAW, *FINISHED)), end_s)
    return start, end


def tool_temperature_max(blocks: Sequence[Any], window: tuple[float, float]) -> float:
    """Highest finite T_F sample of the ``ToolTemperature`` blocks inside ``window``, °C."""
    best = -math.inf
    for b in blocks:
        t = stamp_s(b) + b.sample_period_s * np.arange(len(b.temperature_c))
        v = np.asarray(b.temperature_c, dtype=float)
        v = v[(t >= window[0]) & (t <= window[1]) & np.isfinite(v)]
        if len(v):
            best = max(best, float(v.max()))
    return best


def force_max(blocks: Sequence[Any], window: tuple[float, float]) -> float:
    """Highest revolution-mean axial force of the ``ForceTorque`` blocks in ``window``, N."""
    inside = [b for b in blocks if window[0] <= stamp_s(b) <= window[1]]
    if not inside:
        return -math.inf
    samples = np.concatenate([np.asarray(b.axial_force_n, dtype=float) for b in inside])
    samples = samples[np.isfinite(samples)]
    # about one revolution at 500 1/min (0.12 s): the run-out mostly averages out
    return float(revolution_mean(samples, 120).max()) if len(samples) else -math.inf


def same_value(before: Any, after: Any) -> bool:
    """Whether a parameter value is unchanged (NaN counts as equal to NaN)."""
    return after == before or (
        isinstance(after, float)
        and isinstance(before, float)
        and math.isnan(after)
        and math.isnan(before)
    )

"""Synthetic weld recordings for tests, demos and benchmarks (numpy + rosbags serializer).

:func:`generate_weld` produces a realistic message stream of one weld on every topic of
``fpj_common.topics.WELD_TOPICS`` at the rates of ``docs/design.md`` (sensor blocks at the
0.02 s machine tick, 220 Hz tool temperature with NaN drop-outs, 1 kHz force with spindle
unbalance, 10 Hz status / temperature MPC / estimator), serialized to CDR with the fpj
typestore. It also returns the sample arrays it serialized so that tests can compute the
expected KPIs directly. :func:`write_weld_bag` writes it with :class:`WeldBagWriter`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import TYPE_CHECKING, Any

import numpy as np

from fpj_common import participants, topics
from fpj_common.phases import WeldPhase

from .errors import BagConfigError
from .typestore import WELD_TOPIC_TYPES, fpj_typestore
from .writer import WeldBagConfig, WeldBagWriter, reliable_qos

if TYPE_CHECKING:
    from numpy.typing import NDArray

PHASE_IDLE, PHASE_PLUNGE, PHASE_FEED, PHASE_WITHDRAW, PHASE_DONE, PHASE_ABORTED = tuple(WeldPhase)


@dataclass(frozen=True)
class SyntheticWeldConfig:
    """Parameters of a synthetic weld (units as in the message definitions)."""

    weld_id: str = "synthetic-0001"
    material: str = "pehd_6082"
    feed_rate_mm_min: float = 600.0
    force_setpoint_n: float = 2000.0
    temperature_setpoint_c: float = 240.0
    n_start_rpm: float = 500.0
    seam_length_mm: float = 100.0
    seed: int = 7
    start_time_s: float = 100.0
    plunge_s: float = 2.0
    withdraw_s: float = 0.6
    tick_s: float = 0.02
    tms_rate_hz: float = 220.0
    force_rate_hz: float = 1000.0
    nan_fraction: float = 0.01
    abort_at_mm: float | None = None

    def __post_init__(self) -> None:
        """Validate."""
        if self.seam_length_mm <= 0 or self.feed_rate_mm_min <= 0:
            msg = "seam_length_mm and feed_rate_mm_min must be > 0"
            raise BagConfigError(msg)
        if self.abort_at_mm is not None and not 0 <= self.abort_at_mm < self.seam_length_mm:
            msg = f"abort_at_mm must lie in [0, seam_length_mm), got {self.abort_at_mm}"
            raise BagConfigError(msg)

    @property
    def feed_start_s(self) -> float:
        """Sim time at which FEED starts, s."""
        return self.start_time_s + self.plunge_s

    @property
    def feed_speed_mm_s(self) -> float:
        """Feed speed, mm/s."""
        return self.feed_rate_mm_min / 60.0

    def time_at_position_s(self, x_mm: float) -> float:
        """Sim time at which the tool reaches seam position ``x_mm`` during FEED, s."""
        return self.feed_start_s + x_mm / self.feed_speed_mm_s

    def job(self) -> dict[str, Any]:
        """The WeldJob fields as a dict."""
        return {
            "weld_id": self.weld_id,
            "material": self.material,
            "feed_rate_mm_min": self.feed_rate_mm_min,
            "force_setpoint_n": self.force_setpoint_n,
            "temperature_setpoint_c": self.temperature_setpoint_c,
            "n_start_rpm": self.n_start_rpm,
            "seam_length_mm": self.seam_length_mm,
            "seed": self.seed,
            "temperature_control": True,
            "speed_schedule_position_mm": [],
            "speed_schedule_rpm": [],
            "target_joining_temperature_c": math.nan,
            "target_melt_depth_mm": math.nan,
        }


@dataclass
class SyntheticWeld:
    """The serialized messages of a synthetic weld and the samples behind them."""

    config: SyntheticWeldConfig
    #: (topic, msgtype, log time ns, CDR bytes) in log-time order
    messages: list[tuple[str, str, int, bytes]] = field(default_factory=list)
    #: sample arrays per quantity: ``"<name>_t_s"`` times and ``"<name>"`` values
    samples: dict[str, NDArray[np.float64]] = field(default_factory=dict)
    final_phase: int = PHASE_DONE
    counters: dict[str, int] = field(default_factory=dict)

    def count(self, topic: str) -> int:
        """Messages on ``topic``."""
        return sum(1 for m in self.messages if m[0] == topic)


def _stamp(store: Any, t_s: float) -> Any:
    ns = round(t_s * 1e9)
    time_cls = store.types["builtin_interfaces/msg/Time"]
    header_cls = store.types["std_msgs/msg/Header"]
    return header_cls(
        stamp=time_cls(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=""
    )


def _phase_at(cfg: SyntheticWeldConfig, t: float, t_end_feed: float, t_done: float) -> int:
    if t < cfg.feed_start_s:
        return PHASE_PLUNGE
    if t < t_end_feed:
        return PHASE_FEED
    if t < t_done:
        return PHASE_WITHDRAW if cfg.abort_at_mm is None else PHASE_ABORTED
    return PHASE_DONE if cfg.abort_at_mm is None else PHASE_ABORTED


def generate_weld(cfg: SyntheticWeldConfig | None = None) -> SyntheticWeld:
    """Generate the message stream of one weld (see module docstring)."""
    cfg = cfg or SyntheticWeldConfig()
    rng = np.random.default_rng(cfg.seed)
    store = fpj_typestore()
    types = store.types
    weld = SyntheticWeld(cfg)
    x_end = cfg.seam_length_mm if cfg.abort_at_mm is None else cfg.abort_at_mm
    t_end_feed = cfg.time_at_position_s(x_end)
    t_done = t_end_feed + (cfg.withdraw_s if cfg.abort_at_mm is None else cfg.tick_s)
    weld.final_phase = PHASE_DONE if cfg.abort_at_mm is None else PHASE_ABORTED
    n_ticks = math.ceil((t_done - cfg.start_time_s) / cfg.tick_s) + 1
    ticks = cfg.start_time_s + cfg.tick_s * np.arange(1, n_ticks + 1, dtype=np.float64)

    def position(t: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.clip((t - cfg.feed_start_s) * cfg.feed_speed_mm_s, 0.0, x_end)

    def tool_temperature(t: NDArray[np.float64]) -> NDArray[np.float64]:
        tau = np.maximum(t - cfg.start_time_s, 0.0)
        rise = cfg.temperature_setpoint_c - (cfg.temperature_setpoint_c - 25.0) * np.exp(
            -tau / 1.5
        )
        overshoot = (
            12.0 * np.exp(-np.maximum(t - cfg.feed_start_s, 0) / 2.0) * (t > cfg.feed_start_s)
        )
        return rise + overshoot + 3.0 * np.sin(0.8 * tau) + rng.normal(0.0, 2.0, t.shape)

    def axial_force(t: NDArray[np.float64]) -> NDArray[np.float64]:
        tau = np.maximum(t - cfg.start_time_s, 0.0)
        ramp = cfg.force_setpoint_n * np.minimum(tau / (0.5 * cfg.plunge_s), 1.0)
        unbalance = 180.0 * np.sin(2 * np.pi * cfg.n_start_rpm / 60.0 * tau)
        return ramp + unbalance * (tau > 0.5 * cfg.plunge_s) + rng.normal(0.0, 60.0, t.shape)

    # ToolTemperature samples at 220 Hz, delivered per tick when they "arrived" (latency)
    # sensor clocks are not aligned with the machine tick (no sample sits on a window edge)
    tms_t = (
        cfg.start_time_s
        + 0.00137
        + np.arange(0, (t_done - cfg.start_time_s) * cfg.tms_rate_hz) / (cfg.tms_rate_hz)
    )
    tms_v = tool_temperature(tms_t)
    tms_v[rng.random(tms_v.shape) < cfg.nan_fraction] = math.nan
    tms_arrival = tms_t + 0.004 + rng.uniform(0.0, 0.006, tms_t.shape)
    tms_arrival = np.maximum.accumulate(tms_arrival)  # in order
    f_t = (
        cfg.start_time_s
        + 0.00031
        + np.arange(0, (t_done - cfg.start_time_s) * cfg.force_rate_hz) / (cfg.force_rate_hz)
    )
    f_v = axial_force(f_t)
    torque = 25.0 + 0.004 * f_v + rng.normal(0.0, 0.5, f_t.shape)

    speed = np.where(
        ticks < cfg.feed_start_s,
        cfg.n_start_rpm,
        cfg.n_start_rpm + 150.0 * (1 - np.exp(-np.maximum(ticks - cfg.feed_start_s, 0) / 3.0)),
    )
    speed = np.where(ticks >= t_end_feed, speed * np.exp(-(ticks - t_end_feed) * 5.0), speed)
    depth = np.where(
        ticks < cfg.start_time_s + 0.5 * cfg.plunge_s,
        -1.0 + 3.0 * (ticks - cfg.start_time_s) / cfg.plunge_s,
        0.5,
    )
    depth = depth + 0.05 * np.sin(0.5 * ticks)
    depth = np.where(ticks >= t_end_feed, 0.5 - 6.0 * (ticks - t_end_feed), depth)
    x_ticks = position(ticks)
    phases = np.array([_phase_at(cfg, t, t_end_feed, t_done) for t in ticks])

    out: list[tuple[str, str, int, bytes]] = []

    def emit(topic: str, t_log: float, msg: Any) -> None:
        msgtype = WELD_TOPIC_TYPES[topic]
        out.append((topic, msgtype, round(t_log * 1e9), bytes(store.serialize_cdr(msg, msgtype))))

    job_msg = types["fpj_interfaces/msg/WeldJob"](
        **{
            k: (np.array(v, dtype=np.float64) if isinstance(v, list) else v)
            for k, v in cfg.job().items()
        }
    )
    counters = {
        "spindle_commands_clamped": 0,
        "plunge_commands_clamped": 0,
        "commands_non_finite": 0,
        "watchdog_holds": 0,
        "setpoints_clamped": 0,
    }
    tt_idx = f_idx = 0
    seq_plunge = seq_spindle = 0
    last_phase = -1
    thermal_rows: list[tuple[float, float, float, float, float]] = []
    solve: dict[str, list[tuple[float, float]]] = {"force": [], "temperature": []}
    status_rows: list[tuple[float, int]] = []
    horizon = 10
    for k, t in enumerate(ticks):
        phase = int(phases[k])
        t - cfg.tick_s
        # sensor blocks: force samples in (t_prev, t], temperature samples arrived in it
        f_hi = int(np.searchsorted(f_t, t, side="right"))
        if f_hi > f_idx:
            emit(
                topics.FORCE_TORQUE,
                t,
                types["fpj_interfaces/msg/ForceTorque"](
                    header=_stamp(store, f_t[f_idx]),
                    first_sequence=f_idx,
                    sample_period_s=1.0 / cfg.force_rate_hz,
                    axial_force_n=f_v[f_idx:f_hi].copy(),
                    torque_nm=torque[f_idx:f_hi].copy(),
                ),
            )
            f_idx = f_hi
        tt_hi = int(np.searchsorted(tms_arrival, t, side="right"))
        if tt_hi > tt_idx:
            emit(
                topics.TOOL_TEMPERATURE,
                t,
                types["fpj_interfaces/msg/ToolTemperature"](
                    header=_stamp(store, tms_t[tt_idx]),
                    first_sequence=tt_idx,
                    sample_period_s=1.0 / cfg.tms_rate_hz,
                    temperature_c=tms_v[tt_idx:tt_hi].copy(),
                ),
            )
            tt_idx = tt_hi
        emit(
            topics.AXIS_STATE,
            t,
            types["fpj_interfaces/msg/AxisState"](
                header=_stamp(store, t),
                weld_id=cfg.weld_id,
                phase=phase,
                spindle_speed_rpm=float(speed[k]),
                spindle_acceleration_rpm_s=0.0,
                plunge_depth_mm=float(depth[k]),
                plunge_rate_mm_s=0.0,
                feed_rate_mm_min=cfg.feed_rate_mm_min if phase == PHASE_FEED else 0.0,
                seam_position_mm=float(x_ticks[k]),
                seam_length_mm=cfg.seam_length_mm,
            ),
        )
        welding = phase in (PHASE_PLUNGE, PHASE_FEED, PHASE_WITHDRAW)
        force_active = (
            welding and phase != PHASE_WITHDRAW and t > cfg.start_time_s + 0.5 * cfg.plunge_s
        )
        temp_active = phase == PHASE_FEED
        # force MPC every tick, temperature MPC / estimator / set-points every 5th tick
        if welding:
            solve_ms = float(rng.lognormal(math.log(0.8), 0.3))
            solve["force"].append((t, solve_ms))
            emit(
                topics.FORCE_MPC_DIAGNOSTICS,
                t,
                _diagnostics(
                    types,
                    store,
                    t,
                    "force",
                    force_active,
                    cfg.force_setpoint_n,
                    float(f_v[f_hi - 1]),
                    solve_ms,
                    horizon,
                ),
            )
            seq_plunge += 1
            emit(
                topics.PLUNGE_COMMAND,
                t,
                types["fpj_interfaces/msg/PlungeCommand"](
                    header=_stamp(store, t),
                    source=participants.FORCE_MPC,
                    sequence=seq_plunge,
                    depth_mm=float(depth[k]),
                ),
            )
        if k % 5 == 0 and welding:
            solve_ms = float(rng.lognormal(math.log(2.5), 0.4))
            solve["temperature"].append((t, solve_ms))
            emit(
                topics.TEMPERATURE_MPC_DIAGNOSTICS,
                t,
                _diagnostics(
                    types,
                    store,
                    t,
                    "temperature",
                    temp_active,
                    cfg.temperature_setpoint_c,
                    float(np.nanmean(tms_v[max(tt_idx - 5, 0) : tt_idx])) if tt_idx else 25.0,
                    solve_ms,
                    horizon,
                ),
            )
            seq_spindle += 1
            emit(
                topics.SPINDLE_COMMAND,
                t,
                types["fpj_interfaces/msg/SpindleCommand"](
                    header=_stamp(store, t),
                    source=participants.TEMPERATURE_MPC,
                    sequence=seq_spindle,
                    mode=1,
                    speed_rpm=0.0,
                    acceleration_rpm_s=float(rng.normal(0, 20)),
                ),
            )
            emit(
                topics.TEMPERATURE_SETPOINT,
                t,
                types["fpj_interfaces/msg/Setpoint"](
                    header=_stamp(store, t),
                    source="feedforward",
                    value=cfg.temperature_setpoint_c,
                    clamp_reason="",
                ),
            )
            emit(
                topics.FORCE_SETPOINT,
                t,
                types["fpj_interfaces/msg/Setpoint"](
                    header=_stamp(store, t),
                    source="job",
                    value=cfg.force_setpoint_n,
                    clamp_reason="",
                ),
            )
            valid = phase == PHASE_FEED
            t_f = float(tool_temperature(np.array([t]))[0])
            t_j = t_f - 35.0 + float(rng.normal(0, 1.0)) if valid else math.nan
            melt = 0.6 + 0.1 * math.sin(t) if valid else math.nan
            thermal_rows.append((t, t_j, t_j + 4.0, melt, 1.0 if valid else 0.0))
            emit(
                topics.THERMAL_ESTIMATE,
                t,
                types["fpj_interfaces/msg/ThermalEstimate"](
                    header=_stamp(store, t),
                    weld_id=cfg.weld_id,
                    valid=valid,
                    flag="" if valid else "not feeding",
                    tool_temperature_c=t_f,
                    tool_pass_time_s=25.0 / cfg.feed_speed_mm_s,
                    joining_temperature_c=t_j,
                    peak_joining_temperature_c=t_j + 4.0,
                    melt_layer_thickness_mm=melt,
                    feedforward_setpoint_c=math.nan,
                    depth_mm=np.linspace(0.0, 5.0, 6),
                    peak_temperature_c=np.linspace(t_f, 40.0, 6),
                    target_unreachable=False,
                ),
            )
        if phase == PHASE_FEED and k % 97 == 0:
            counters["spindle_commands_clamped"] += 1
        if phase == PHASE_FEED and k % 211 == 0:
            counters["plunge_commands_clamped"] += 1
        if phase != last_phase or (welding and k % 5 == 0):
            status_rows.append((t, phase))
            emit(
                topics.WELD_STATUS,
                t,
                types["fpj_interfaces/msg/WeldStatus"](
                    header=_stamp(store, t),
                    weld_id=cfg.weld_id,
                    phase=phase,
                    contact=welding and t > cfg.start_time_s + 0.3 * cfg.plunge_s,
                    force_control_active=force_active,
                    temperature_control_active=temp_active,
                    phase_elapsed_s=0.0,
                    message="aborted by operator" if phase == PHASE_ABORTED else "",
                    job=job_msg,
                    **counters,
                ),
            )
            last_phase = phase
    out.sort(key=lambda m: m[2])
    weld.messages = out
    weld.counters = counters
    thermal = np.array(thermal_rows, dtype=np.float64).reshape(-1, 5)
    weld.samples = {
        "tool_temperature_t_s": tms_t[:tt_idx],
        "tool_temperature_c": tms_v[:tt_idx],
        "axial_force_t_s": f_t[:f_idx],
        "axial_force_n": f_v[:f_idx],
        "axis_t_s": ticks,
        "seam_position_mm": x_ticks,
        "thermal_t_s": thermal[:, 0],
        "joining_temperature_c": thermal[:, 1],
        "peak_joining_temperature_c": thermal[:, 2],
        "melt_layer_thickness_mm": thermal[:, 3],
        "thermal_valid": thermal[:, 4],
        "force_solve_t_s": np.array([r[0] for r in solve["force"]]),
        "force_solve_time_ms": np.array([r[1] for r in solve["force"]]),
        "temperature_solve_t_s": np.array([r[0] for r in solve["temperature"]]),
        "temperature_solve_time_ms": np.array([r[1] for r in solve["temperature"]]),
        "status_t_s": np.array([r[0] for r in status_rows]),
        "status_phase": np.array([r[1] for r in status_rows], dtype=np.float64),
    }
    return weld


def _diagnostics(
    types: Any,
    store: Any,
    t: float,
    controller: str,
    active: bool,
    setpoint: float,
    measurement: float,
    solve_ms: float,
    horizon: int,
) -> Any:
    return types["fpj_interfaces/msg/MpcDiagnostics"](
        header=_stamp(store, t),
        controller=controller,
        active=active,
        fallback=False,
        reason="" if active else "inactive",
        setpoint=setpoint,
        measurement=measurement,
        disturbance_estimate=0.0,
        applied_input=0.0,
        solve_time_ms=solve_ms,
        solver_status="solved",
        solver_status_val=1,
        iterations=12,
        cost=1.0,
        step_s=0.02 if controller == "force" else 0.1,
        predicted_output=np.full(horizon, setpoint),
        planned_input=np.zeros(horizon),
        setpoint_clamp_reason="",
        output_limit=290.0 if controller == "temperature" else math.nan,
        output_guard_reason="",
        profile="fpj",
        model=f"synthetic {controller} model",
    )


def write_weld_bag(
    weld: SyntheticWeld,
    config: WeldBagConfig,
    *,
    started: datetime | None = None,
    upto: int | None = None,
    close: bool = True,
) -> WeldBagWriter:
    """Write ``weld`` into a new bag (all WELD_TOPICS registered first).

    Args:
        weld: the generated weld.
        config: output folder and storage.
        started: wall-clock start (names the bag); default a fixed date for reproducibility.
        upto: write only the first ``upto`` messages.
        close: close the bag with the outcome (else it is returned open).

    Returns:
        the writer (closed unless ``close`` is false); ``writer.path`` is the bag.
    """
    cfg = weld.config
    started = started or datetime(2021, 6, 1, 12, 0, 0, tzinfo=UTC)
    writer = WeldBagWriter(config, weld_id=cfg.weld_id, job=cfg.job(), started=started).open()
    for topic in topics.WELD_TOPICS:
        writer.add_topic(
            topic,
            WELD_TOPIC_TYPES[topic],
            qos=[reliable_qos(50, transient_local=topic == topics.WELD_STATUS)],
        )
    for topic, _, t_ns, data in weld.messages[:upto]:
        writer.write(topic, t_ns, data)
    if close:
        writer.close(
            outcome={
                "phase": "DONE" if weld.final_phase == PHASE_DONE else "ABORTED",
                "message": "",
                **weld.counters,
            }
        )
    return writer

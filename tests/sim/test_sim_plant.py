"""The physical plant: thermal network, friction law, seam disturbances (docs/sim.md)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fpj_common import materials as db
from fpj_common.jobs import WeldJobSpec
from fpj_sim.core.config import MachineConfig
from fpj_sim.core.machine import MachineSim, Phase, TickOutput
from fpj_sim.core.materials import TABLE2, get_preset
from fpj_sim.core.plant import (
    DISTURBANCE_FIELDS,
    MAX_FRICTION_AMPLITUDE,
    SeamDisturbance,
    SeamProfile,
    ThermalNetwork,
    friction_velocity_factor,
    peak_power_speed_rpm,
    steady_state_c,
)
from fpj_sim.core.plant_table import PLANT_TABLE, plant_params
from fpj_sim.core.scripted import ScriptedController, run_until_end
from fpj_sim.core.sensors import SensorConfig
from fpj_sim.core.thermal import ThermalPlant, equilibrium_temperature_c
from fpj_sim.errors import ConfigError, UnknownMaterialError

PEHD = plant_params("pehd_6082")


def test_every_preset_has_a_plant_row_and_unknown_is_rejected() -> None:
    assert set(PLANT_TABLE) == {"pehd_6082", "pa6gf30_6082", "ppscf_2024"}
    with pytest.raises(UnknownMaterialError):
        plant_params("steel_on_wood")


def test_invalid_plant_parameters_are_rejected() -> None:
    with pytest.raises(ConfigError):
        replace(PEHD, zone_capacity_j_k=0.0)
    with pytest.raises(ConfigError):
        replace(PEHD, friction_variation=math.nan)
    for share in (0.0, 1.2):
        with pytest.raises(ConfigError, match=r"heat_into_sheet must lie in \(0, 1\], got"):
            replace(PEHD, heat_into_sheet=share)
    with pytest.raises(ConfigError):
        MachineConfig(plant_model="exact")
    with pytest.raises(ConfigError):
        MachineConfig(disturbance_scale=-1.0)


def test_network_settles_at_its_closed_form_steady_state() -> None:
    net = ThermalNetwork(PEHD, sample_period_s=1e-3, free_cooling_tau_s=30.0, ambient_c=22.0)
    power = np.full(50, 800.0)
    contact = np.ones(50, dtype=bool)
    for _ in range(20 * 400):  # 400 s
        net.step_block(power, 450.0, contact)
    zone, surround = steady_state_c(PEHD, 800.0, 450.0, ambient_c=22.0)
    assert net.zone_c == pytest.approx(zone, abs=0.05)
    assert net.surround_c == pytest.approx(surround, abs=0.05)
    assert net.temperature_c == pytest.approx(zone, abs=0.05)  # the tip follows the zone


def test_network_is_not_eq7_outside_the_identification_range() -> None:
    """At 150 mm/min eq. (7) (Table 2, identified at 250..700) extrapolates far too hot."""
    power = 400.0
    zone, _ = steady_state_c(PEHD, power, 150.0, ambient_c=22.0)
    eq7 = float(equilibrium_temperature_c(TABLE2, power, 150.0))
    assert eq7 - zone > 20.0
    # and at zero power the network is at ambient, eq. (7) at c4 T_inf + c2 v + c3 v^2
    cold, _ = steady_state_c(PEHD, 0.0, 150.0, ambient_c=22.0)
    assert cold == pytest.approx(22.0)


def test_tip_lags_the_zone() -> None:
    net = ThermalNetwork(PEHD, sample_period_s=1e-3, free_cooling_tau_s=30.0, ambient_c=22.0)
    tip = net.step_block(np.full(50, 3000.0), 450.0, np.ones(50, dtype=bool))
    assert net.zone_c > tip[-1] > 22.0


def test_friction_falls_with_sliding_velocity() -> None:
    """exp(-lambda_v (w - w_ref) r_eff), 1 at n_ref; the table's law: -31 % from 300 to 1000."""
    n_ref = PEHD.friction_reference_speed_rpm
    speeds = np.array([n_ref, 300.0, 1000.0, 1200.0])
    factor = friction_velocity_factor(PEHD, speeds)
    assert factor[0] == pytest.approx(1.0)
    assert np.all(np.diff(factor) < 0.0)
    r_eff_m = (2.0 / 3.0) * 12.5e-3
    dw = (1000.0 - 300.0) * 2.0 * math.pi / 60.0
    expected = math.exp(-PEHD.friction_velocity_coeff_s_m * dw * r_eff_m)
    assert factor[2] / factor[1] == pytest.approx(expected, rel=1e-12)
    assert factor[2] / factor[1] == pytest.approx(0.69, abs=0.01)


def test_power_still_rises_with_speed_over_the_mpc_range() -> None:
    """M·w at a fixed temperature grows with n up to 1200 1/min (the controllers can heat)."""
    speeds = np.linspace(150.0, 1200.0, 50)
    power = speeds * friction_velocity_factor(PEHD, speeds)
    assert np.all(np.diff(power) > 0.0)
    # but flattens: the last 100 1/min add far less than the first
    assert power[-1] - power[-6] < 0.5 * (power[5] - power[0])


@pytest.mark.parametrize("coeff", [0.3, 0.6, 0.8])
def test_peak_power_speed_is_where_the_friction_power_tops(coeff: float) -> None:
    params = replace(PEHD, friction_velocity_coeff_s_m=coeff)
    peak = peak_power_speed_rpm(params)
    speeds = np.linspace(100.0, 8000.0, 79001)
    power = speeds * friction_velocity_factor(params, speeds)
    assert speeds[np.argmax(power)] == pytest.approx(peak, abs=0.1)
    assert peak_power_speed_rpm(replace(PEHD, friction_velocity_coeff_s_m=0.0)) == math.inf


def test_seam_profile_unit_variance_and_correlation_length() -> None:
    rng = np.random.default_rng(7)
    x = np.arange(0.0, 200.0, 0.5)
    values = []
    for _ in range(300):
        profile = SeamProfile(rng, 20.0)
        values.append([profile(p) for p in x])
    v = np.asarray(values)
    assert v.var() == pytest.approx(1.0, rel=0.1)
    lag = 40  # 20 mm
    corr = float(np.mean(v[:, :-lag] * v[:, lag:]))
    assert corr == pytest.approx(math.exp(-1.0), abs=0.1)


def test_advection_factor_is_the_feed_rate_seen_by_the_advection() -> None:
    """k_z and k_in carry the feed rate only: a factor f at v is exactly the plant at f·v."""
    nets = [
        ThermalNetwork(PEHD, sample_period_s=1e-3, free_cooling_tau_s=30.0, ambient_c=22.0)
        for _ in range(3)
    ]
    power = np.full(50, 900.0)
    contact = np.ones(50, dtype=bool)
    for _ in range(200):  # 10 s
        a = nets[0].step_block(power, 450.0, contact, advection_factor=1.2)
        b = nets[1].step_block(power, 540.0, contact)
        c = nets[2].step_block(power, 450.0, contact)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    assert nets[0].surround_c == pytest.approx(nets[1].surround_c, abs=1e-12)
    # more material carried away: colder, by the closed-form steady state's amount
    hot, _ = steady_state_c(PEHD, 900.0, 450.0, ambient_c=22.0)
    cold, _ = steady_state_c(PEHD, 900.0, 540.0, ambient_c=22.0)
    assert c[-1] - a[-1] > 0.0
    assert hot - cold > 5.0


def test_the_advection_variation_is_drawn_after_the_others() -> None:
    """Adding the advection variation leaves a seed's friction, contact and height as they were."""
    x = np.linspace(0.0, 200.0, 41)
    base = replace(
        PEHD, friction_variation=0.1, contact_variation=0.1, thickness_variation_mm=0.01
    )
    with_adv = replace(base, advection_variation=0.1, advection_correlation_mm=40.0)
    a = SeamDisturbance(base, np.random.default_rng(3))
    b = SeamDisturbance(with_adv, np.random.default_rng(3))
    for p in x:
        assert a.friction_factor(p, 240.0) == b.friction_factor(p, 240.0)
        assert a.contact_factor(p) == b.contact_factor(p)
        assert a.height_mm(p) == b.height_mm(p)
        assert a.advection_factor(p) == 1.0
    values = np.array([b.advection_factor(p) for p in x])
    assert values.std() > 0.02
    assert values.min() >= 0.2
    assert (
        replace(with_adv, advection_variation=0.0).scaled_disturbances(2.0).advection_variation
        == 0
    )
    assert with_adv.scaled_disturbances(0.5).advection_variation == pytest.approx(0.05)


def _weld(config: MachineConfig, *, speed_rpm: float, seed: int = 5) -> list[TickOutput]:
    machine = MachineSim(config)
    job = WeldJobSpec(feed_rate_mm_min=600.0, seam_length_mm=120.0, seed=seed)
    assert machine.start(job).accepted
    return run_until_end(machine, ScriptedController(2000.0, speed_rpm=speed_rpm))


def test_the_disturbance_depends_on_the_seam_position_and_seed_only() -> None:
    params = replace(PEHD, friction_variation=0.1, contact_variation=0.1)
    a = SeamDisturbance(params, np.random.default_rng(3))
    b = SeamDisturbance(params, np.random.default_rng(3))
    c = SeamDisturbance(params, np.random.default_rng(4))
    x = np.linspace(0.0, 200.0, 41)
    fa = [a.friction_factor(p, 240.0) for p in x]
    assert fa == [b.friction_factor(p, 240.0) for p in x]
    assert fa != [c.friction_factor(p, 240.0) for p in x]


def test_the_friction_variation_grows_with_the_zone_temperature_by_its_scale() -> None:
    """a(T_z) = a·exp((T_z − T_ref)/T_e); T_e = 0: the same at every temperature."""
    flat = replace(PEHD, friction_variation=0.1, friction_temperature_scale_k=0.0)
    hot = replace(flat, friction_temperature_scale_k=50.0, friction_reference_temperature_c=240.0)
    a = SeamDisturbance(flat, np.random.default_rng(3))
    b = SeamDisturbance(hot, np.random.default_rng(3))
    assert a.friction_amplitude(150.0) == a.friction_amplitude(340.0) == 0.1
    assert b.friction_amplitude(240.0) == pytest.approx(0.1)
    assert b.friction_amplitude(290.0) == pytest.approx(0.1 * math.e)
    assert b.friction_amplitude(190.0) == pytest.approx(0.1 / math.e)
    # the growth saturates (a runaway would feed on its own heat), even far beyond any weld
    assert b.friction_amplitude(240.0 + 50.0 * math.log(5.0) + 1.0) == MAX_FRICTION_AMPLITUDE
    assert b.friction_amplitude(1e6) == MAX_FRICTION_AMPLITUDE
    for p in np.linspace(0.0, 200.0, 41):
        # the same realisation ξ(x), scaled by the amplitude at the zone's temperature
        assert b.friction_factor(p, 240.0) == a.friction_factor(p, 240.0)
        xi = (a.friction_factor(p, 240.0) - 1.0) / 0.1
        assert b.friction_factor(p, 265.0) == pytest.approx(
            max(1.0 + 0.1 * math.exp(0.5) * xi, 0.2)
        )


def test_the_machine_scales_the_friction_variation_at_its_zone_temperature() -> None:
    """A weld with T_e shows the variation its hot zone gives, not the reference's."""
    base = replace(
        PEHD,
        friction_variation=0.1,
        friction_temperature_scale_k=0.0,
        friction_reference_temperature_c=240.0,
    )
    flat = [o.tool_temperature_c for o in _weld(MachineConfig(plant_params=base), speed_rpm=400.0)]
    scaled = replace(base, friction_temperature_scale_k=40.0)
    temps = [
        o.tool_temperature_c for o in _weld(MachineConfig(plant_params=scaled), speed_rpm=400.0)
    ]
    quiet = replace(base, friction_variation=0.0)
    none = np.array(
        [o.tool_temperature_c for o in _weld(MachineConfig(plant_params=quiet), speed_rpm=400.0)]
    )
    # at 400 1/min and 600 mm/min T_F stays 35-90 K below 240 degC in the weld's second half:
    # the variation the friction makes of T_F (against the same seed without it) is smaller,
    # e^(-35/40) = 0.42 at the hottest; measured 0.51 (the zone runs hotter than T_F)
    late = slice(len(flat) // 2, None)
    assert max(none[late]) < 215.0
    spread_flat = np.std(np.array(flat)[late] - none[late])
    spread_scaled = np.std(np.array(temps)[late] - none[late])
    assert spread_flat > 1.0
    assert 0.25 < spread_scaled / spread_flat < 0.6


def test_machine_deterministic_for_a_seed_with_disturbances() -> None:
    cfg = MachineConfig(plant_params=replace(PEHD, friction_variation=0.1))
    first = [o.tool_temperature_c for o in _weld(cfg, speed_rpm=400.0)]
    second = [o.tool_temperature_c for o in _weld(cfg, speed_rpm=400.0)]
    assert first == second
    other = [o.tool_temperature_c for o in _weld(cfg, speed_rpm=400.0, seed=6)]
    assert first != other


def test_disturbance_scale_zero_removes_the_variation() -> None:
    params = replace(PEHD, friction_variation=0.2)
    quiet = MachineConfig(plant_params=params, disturbance_scale=0.0)
    base = MachineConfig(plant_params=replace(params, friction_variation=0.0))
    a = [o.tool_temperature_c for o in _weld(quiet, speed_rpm=400.0)]
    b = [o.tool_temperature_c for o in _weld(base, speed_rpm=400.0)]
    assert a == b
    loud = [
        o.tool_temperature_c for o in _weld(MachineConfig(plant_params=params), speed_rpm=400.0)
    ]
    assert loud != a


def test_plant_disturbances_are_the_material_database_values() -> None:
    for name, params in PLANT_TABLE.items():
        database = db.get_combination(name).process_disturbances
        assert {k: getattr(params, k) for k in DISTURBANCE_FIELDS} == database.amplitudes()
    assert PEHD.friction_variation > 0.0  # the calibrated friction variation is on


def test_the_machine_reads_its_disturbances_from_the_material_database(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Switch PE-HD's friction variation off in the database: the weld has none."""
    default = [o.tool_temperature_c for o in _weld(MachineConfig(), speed_rpm=400.0)]
    quiet = [
        o.tool_temperature_c for o in _weld(MachineConfig(disturbance_scale=0.0), speed_rpm=400.0)
    ]
    assert default != quiet
    combination = db.get_combination("pehd_6082")
    off = replace(combination.process_disturbances, friction_variation=0.0)
    monkeypatch.setitem(
        db.COMBINATIONS, "pehd_6082", replace(combination, process_disturbances=off)
    )
    assert plant_params("pehd_6082").friction_variation == 0.0
    patched = [o.tool_temperature_c for o in _weld(MachineConfig(), speed_rpm=400.0)]
    assert patched == quiet


def test_invalid_process_disturbances_are_rejected() -> None:
    good = db.get_combination("pehd_6082").process_disturbances
    with pytest.raises(db.MaterialError):
        replace(good, friction_variation=-0.1)
    with pytest.raises(db.MaterialError):
        replace(good, friction_correlation_mm=0.0)
    with pytest.raises(db.MaterialError, match="friction_temperature_scale_k"):
        replace(good, friction_temperature_scale_k=-1.0)
    with pytest.raises(db.MaterialError, match="friction_reference_temperature_c"):
        replace(good, friction_reference_temperature_c=float("nan"))
    with pytest.raises(db.MaterialError):
        db.ProcessDisturbances.calibrated("steel_on_wood")


def test_ideal_option_is_eq7_exactly() -> None:
    machine = MachineSim(MachineConfig(plant_model="ideal"))
    assert isinstance(machine._thermal, ThermalPlant)
    assert machine._thermal.params == get_preset("pehd_6082").thermal


def test_physical_weld_is_done_and_self_regulating() -> None:
    """Speed step at 1750 N: the power jumps, then softening lowers M and P falls back."""
    job = WeldJobSpec(
        feed_rate_mm_min=450.0,
        seam_length_mm=200.0,
        force_setpoint_n=1750.0,
        temperature_control=False,
        n_start_rpm=400.0,
        speed_schedule_position_mm=(60.0,),
        speed_schedule_rpm=(1100.0,),
        seed=3,
    )
    # no sensor noise, no friction variation: the softening alone
    config = MachineConfig(sensors=SensorConfig(noise_scale=0.0), disturbance_scale=0.0)
    machine = MachineSim(config)
    machine.start(job)
    power, where = [], []

    def on_tick(out: TickOutput) -> None:
        if out.axis.phase == Phase.FEED:
            torque = out.force_torque.torque_nm.mean()
            power.append(float(torque * out.axis.spindle_speed_rpm * 2 * math.pi / 60))
            where.append(out.axis.seam_position_mm)

    outs = run_until_end(machine, ScriptedController(1750.0), on_tick=on_tick)
    assert outs[-1].axis.phase == Phase.DONE
    p, x = np.asarray(power), np.asarray(where)
    before = p[(x >= 50) & (x < 59)].mean()
    spike = p[(x >= 62) & (x < 66)].mean()
    later = p[(x >= 170) & (x < 190)].mean()
    assert spike > 1.5 * before
    assert later < 0.85 * spike

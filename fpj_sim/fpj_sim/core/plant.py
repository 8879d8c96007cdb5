"""The physical plant: thermal network, friction law, seeded disturbances along the seam.

docs/sim.md, "The physical plant".

Eq. (7) is *not* this plant: it is the first-order approximation the paper identified from
step responses (section 4.2). The network has the paper's own heat flows (eq. (1)–(6)), but
with the surrounding material temperature T_in as a state of its own (eq. (5) is its
quasi-static limit), temperature-dependent losses, advection proportional to the feed rate
and the thermocouple inside the tool behind the face:

    C_z dT_z/dt   = eta P - (G_b + g_b dT_z) dT_z - (H + k_z v)(T_z - T_in)
    C_in dT_in/dt = H (T_z - T_in) - (G_in + g_in dT_in + k_in v) dT_in
    (dT = T - T_inf)
    tau_tip dT_tip/dt = T_z - T_tip

T_z is the friction zone (tool face and the sheet under it), T_in the surrounding sheet and
plastic ahead of and beside the tool, T_tip the tool at the thermocouple (6.25 mm from the centre,
section 3.2); the sensor's junction lag and noise follow in ``core/sensors.py``.

Every physical and disturbance parameter of one material combination is one frozen
:class:`PlantParams` (``core/plant_table.py``: the thermal network calibrated once by
``scripts/calibrate_plant.py``, the process disturbances from the material database,
``fpj_common.materials.MaterialCombination.process_disturbances``), which an uncertainty
model can perturb with ``dataclasses.replace``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from fpj_common.materials import ProcessDisturbances
from fpj_sim.core.signals import FloatArray, first_order_response
from fpj_sim.errors import ConfigError

RPM_TO_RAD_S = 2.0 * math.pi / 60.0
#: radius of the friction law's sliding velocity, r_eff = 2R/3 of the 25 mm tool face, m
FRICTION_RADIUS_M = (2.0 / 3.0) * 12.5e-3
#: the largest 1-sigma friction variation the temperature growth of the variation reaches
MAX_FRICTION_AMPLITUDE = 0.5
#: the fields of :class:`PlantParams` that come from the material database's
#: :class:`~fpj_common.materials.ProcessDisturbances` (same names)
DISTURBANCE_FIELDS = (
    "friction_variation",
    "friction_correlation_mm",
    "contact_variation",
    "contact_correlation_mm",
    "thickness_variation_mm",
    "thickness_correlation_mm",
    "advection_variation",
    "advection_correlation_mm",
    "friction_temperature_scale_k",
    "friction_reference_temperature_c",
)


@dataclass(frozen=True)
class PlantParams:
    """Physical and disturbance parameters of the plant for one material combination.

    Thermal network (W/K, J/K; v in mm/min):

    Attributes:
        zone_capacity_j_k: C_z, heat capacity of the friction zone (tool face + sheet under
            the tool), J/K.
        zone_loss_w_k: G_b, loss of the zone to the backing plate and into the tool holder at
            ambient temperature, W/K.
        zone_loss_quadratic_w_k2: g_b, rise of the zone's loss conductance per K of excess
            temperature, W/K².
        zone_surround_w_k: H, conduction from the zone into the surrounding sheet, W/K.
        zone_advection_w_k_per_mm_min: k_z, material that the feed carries through the zone
            (enters at T_in, leaves at T_z), W/K per mm/min.
        surround_capacity_j_k: C_in, heat capacity of the surrounding sheet and plastic, J/K.
        surround_loss_w_k: G_in, loss of the surroundings to the backing plate and the far
            sheet, W/K.
        surround_advection_w_k_per_mm_min: k_in, cold material the feed brings into the
            surroundings, W/K per mm/min.
        surround_loss_quadratic_w_k2: g_in, rise of the surroundings' loss conductance per
            K of excess temperature (the plastic under the hot sheet softens, melts and wets
            it, so its contact conductance grows with temperature), W/K².
        heat_into_sheet: eta, fraction of the spindle power that heats the zone (the rest
            leaves through the tool into the spindle).
        tip_lag_s: tau_tip, conduction lag from the tool face to the thermocouple, s.
        friction_velocity_coeff_s_m: lambda_v of ``mu ∝ exp(-lambda_v (w - w_ref) r_eff)``,
            friction falling with the sliding velocity, s/m.
        friction_reference_speed_rpm: n_ref at which the velocity factor is 1, 1/min.

    Process disturbances along the seam (seeded by the job's seed, functions of the seam
    position x only, so every controller sees the same realisation); their values come from
    the material database (:meth:`with_disturbances`):

    Attributes:
        friction_variation: relative 1-sigma variation of the friction coefficient (surface
            state, oxide, contamination of the sheet).
        friction_correlation_mm: correlation length of that variation, mm.
        friction_temperature_scale_k: T_e, the temperature over which that variation grows by
            a factor e (``exp((T_z - T_ref) / T_e)``, the tolerances acting more strongly on a
            hotter, softer sheet over a more fluid melt), K; 0 = the same at every temperature.
        friction_reference_temperature_c: T_ref, the zone temperature at which the friction
            variation is ``friction_variation``, degC.
        contact_variation: relative 1-sigma variation of the zone loss G_b and the stiffness
            (sheet-thickness and clamping tolerance: contact to the backing plate).
        contact_correlation_mm: correlation length of that variation, mm.
        thickness_variation_mm: 1-sigma variation of the sheet surface height (thickness
            tolerance, flatness), seen by the plunge depth, mm.
        thickness_correlation_mm: correlation length of the height variation, mm.
        advection_variation: relative 1-sigma variation of the advection conductances k_z and
            k_in (the aluminium's thickness and the width of the heated track: the mass per mm
            of seam that the feed carries through the zone and its surroundings).
        advection_correlation_mm: correlation length of that variation, mm.
    """

    zone_capacity_j_k: float
    zone_loss_w_k: float
    zone_loss_quadratic_w_k2: float
    zone_surround_w_k: float
    zone_advection_w_k_per_mm_min: float
    surround_capacity_j_k: float
    surround_loss_w_k: float
    surround_advection_w_k_per_mm_min: float
    surround_loss_quadratic_w_k2: float = 0.0
    heat_into_sheet: float = 0.9
    tip_lag_s: float = 0.3
    friction_velocity_coeff_s_m: float = 0.6
    friction_reference_speed_rpm: float = 150.0
    friction_variation: float = 0.0
    friction_correlation_mm: float = 20.0
    friction_temperature_scale_k: float = 0.0
    friction_reference_temperature_c: float = 240.0
    contact_variation: float = 0.0
    contact_correlation_mm: float = 20.0
    thickness_variation_mm: float = 0.0
    thickness_correlation_mm: float = 20.0
    advection_variation: float = 0.0
    advection_correlation_mm: float = 20.0

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if not (isinstance(value, float | int) and math.isfinite(value) and value >= 0):
                msg = f"plant parameter {item.name} must be finite and >= 0, got {value!r}"
                raise ConfigError(msg)
        positive = (
            self.zone_capacity_j_k,
            self.surround_capacity_j_k,
            self.zone_surround_w_k,
            self.tip_lag_s,
            self.friction_reference_speed_rpm,
            self.friction_correlation_mm,
            self.contact_correlation_mm,
            self.thickness_correlation_mm,
            self.advection_correlation_mm,
        )
        if not all(v > 0 for v in positive):
            msg = f"plant capacities, H, lags, correlation lengths must be > 0: {self}"
            raise ConfigError(msg)
        if not 0 < self.heat_into_sheet <= 1:
            msg = f"plant heat_into_sheet must lie in (0, 1], got {self.heat_into_sheet!r}"
            raise ConfigError(msg)
        if self.zone_loss_w_k + self.surround_loss_w_k <= 0:
            msg = "the plant needs a loss to ambient (G_b or G_in > 0)"
            raise ConfigError(msg)

    def with_disturbances(self, disturbances: ProcessDisturbances) -> PlantParams:
        """A copy with the disturbance fields of a material combination's database entry."""
        from dataclasses import replace

        return replace(self, **{k: float(getattr(disturbances, k)) for k in DISTURBANCE_FIELDS})

    def scaled_disturbances(self, scale: float) -> PlantParams:
        """A copy with every disturbance amplitude times ``scale`` (0 = none)."""
        from dataclasses import replace

        return replace(
            self,
            friction_variation=self.friction_variation * scale,
            contact_variation=self.contact_variation * scale,
            thickness_variation_mm=self.thickness_variation_mm * scale,
            advection_variation=self.advection_variation * scale,
        )


def friction_velocity_factor(params: PlantParams, speed_rpm: FloatArray | float) -> FloatArray:
    """Factor of the friction coefficient for the sliding velocity at r_eff = 2R/3.

    ``exp(-lambda_v (w - w_ref) r_eff)``: friction falls with the sliding velocity (Nandan
    et al. 2007 form ``mu0 exp(-lambda delta w r)``), 1 at ``friction_reference_speed_rpm``.
    """
    w = np.asarray(speed_rpm, dtype=float) * RPM_TO_RAD_S
    w_ref = params.friction_reference_speed_rpm * RPM_TO_RAD_S
    return np.exp(-params.friction_velocity_coeff_s_m * (w - w_ref) * FRICTION_RADIUS_M)


def peak_power_speed_rpm(params: PlantParams) -> float:
    """The speed of the most friction power at a given zone temperature, 1/min (inf: none).

    ``P = M(T)·ω·exp(−λ_v (ω − ω_ref) r_eff)`` grows with ω up to ``ω = 1/(λ_v r_eff)`` and
    falls beyond, whatever T: the steady temperature at a constant speed rises with the speed
    up to this one.
    """
    lam = params.friction_velocity_coeff_s_m
    return math.inf if lam <= 0.0 else 1.0 / (lam * FRICTION_RADIUS_M) / RPM_TO_RAD_S


def steady_state_c(
    params: PlantParams,
    power_w: float,
    feed_rate_mm_min: float,
    *,
    ambient_c: float,
    contact_factor: float = 1.0,
) -> tuple[float, float]:
    """Steady (T_z, T_in) of the network for a constant power and feed rate, degC."""
    v = feed_rate_mm_min
    a = params.zone_surround_w_k
    zin = a / (a + params.surround_loss_w_k + params.surround_advection_w_k_per_mm_min * v)
    for _ in range(200):
        d, _ = _steady_zone(params, power_w, v, zin, contact_factor)
        g_in = params.surround_loss_w_k + params.surround_loss_quadratic_w_k2 * zin * d
        new = a / (a + g_in + params.surround_advection_w_k_per_mm_min * v)
        if abs(new - zin) < 1e-12:
            break
        zin = 0.5 * (zin + new)
    d, _ = _steady_zone(params, power_w, v, zin, contact_factor)
    return ambient_c + d, ambient_c + zin * d


def _steady_zone(
    params: PlantParams, power_w: float, v: float, zin: float, contact_factor: float
) -> tuple[float, float]:
    """Zone excess temperature for a given ratio ``zin = (T_in - T_inf) / (T_z - T_inf)``."""
    a = params.zone_surround_w_k
    k_zone = a + params.zone_advection_w_k_per_mm_min * v
    heat = params.heat_into_sheet * power_w
    # (G_b + g_b d) d + k_zone (1 - zin) d = heat  (quadratic in d = T_z - T_inf)
    b = params.zone_loss_w_k * contact_factor + k_zone * (1.0 - zin)
    q = params.zone_loss_quadratic_w_k2 * contact_factor
    d = heat / b if q == 0 else (-b + math.sqrt(b * b + 4.0 * q * heat)) / (2.0 * q)
    return d, zin * d


class ThermalNetwork:
    """The three-node thermal plant, integrated sample by sample in vectorised blocks.

    Within one block the coefficients (``G_b(T)``, the advection, the surroundings) are held
    at their values at the block's start: the zone changes by at most a few K per 0.05 s
    tick, so ``G_b`` moves by < 1 % within a block. The zone and the tip use the exact
    zero-order-hold step (``core/signals.py``); the slow surroundings take one exact step per
    block with the block-mean zone temperature.
    """

    def __init__(
        self,
        params: PlantParams,
        *,
        sample_period_s: float,
        free_cooling_tau_s: float,
        ambient_c: float,
    ) -> None:
        """Set up the plant at ambient temperature."""
        self.params = params
        self.ambient_c = ambient_c
        self._dt = sample_period_s
        self._free_tau_s = free_cooling_tau_s
        self._decay_tip = math.exp(-sample_period_s / params.tip_lag_s)
        self.reset()

    def reset(self, temperature_c: float | None = None) -> None:
        """Every node at ``temperature_c`` (ambient by default)."""
        t = self.ambient_c if temperature_c is None else temperature_c
        self.zone_c = t
        self.surround_c = t
        self.tip_c = t

    @property
    def temperature_c(self) -> float:
        """T_F: the tool at the thermocouple, degC (what the thermocouple junction follows)."""
        return self.tip_c

    def step_block(
        self,
        power_w: FloatArray,
        feed_rate_mm_min: float,
        contact: FloatArray,
        *,
        contact_factor: float = 1.0,
        advection_factor: float = 1.0,
    ) -> FloatArray:
        """Integrate one block; the ``n + 1`` tip temperatures (T_F) incl. the start.

        Args:
            power_w: spindle power per sample, W.
            feed_rate_mm_min: feed rate over the block, mm/min.
            contact: per sample, whether the tool rubs on the sheet (bool array).
            contact_factor: multiplier of the zone loss G_b over the block (clamping /
                contact variation along the seam).
            advection_factor: multiplier of the advection conductances k_z and k_in over the
                block (the mass per mm of seam the feed carries, along the seam).
        """
        p = self.params
        amb = self.ambient_c
        n = len(power_w)
        v = feed_rate_mm_min * advection_factor
        dz = self.zone_c - amb
        g_b = (p.zone_loss_w_k + p.zone_loss_quadratic_w_k2 * max(dz, 0.0)) * contact_factor
        k_zone = p.zone_surround_w_k + p.zone_advection_w_k_per_mm_min * v
        g_total = g_b + k_zone
        in_contact = np.asarray(contact, dtype=bool)
        target_contact = (
            p.heat_into_sheet * np.asarray(power_w, dtype=float)
            + g_b * amb
            + k_zone * self.surround_c
        ) / g_total
        decay_contact = math.exp(-self._dt * g_total / p.zone_capacity_j_k)
        decay_free = math.exp(-self._dt / self._free_tau_s)
        target = np.where(in_contact, target_contact, amb)
        decay = np.where(in_contact, decay_contact, decay_free)
        zone = first_order_response(self.zone_c, decay, target)
        tip = first_order_response(self.tip_c, self._decay_tip, zone[:-1])
        # surroundings: one exact step over the block with the block-mean zone temperature
        mean_zone = float(zone[:-1].mean())
        duration = n * self._dt
        if in_contact.any():
            loss = p.surround_loss_w_k + p.surround_loss_quadratic_w_k2 * max(
                self.surround_c - amb, 0.0
            )
            g_out = loss + p.surround_advection_w_k_per_mm_min * v
            g_in = p.zone_surround_w_k + g_out
            goal = (p.zone_surround_w_k * mean_zone + g_out * amb) / g_in
            a = math.exp(-duration * g_in / p.surround_capacity_j_k)
        else:
            goal = amb
            a = math.exp(-duration / self._free_tau_s)
        self.surround_c = a * self.surround_c + (1.0 - a) * goal
        self.zone_c = float(zone[-1])
        self.tip_c = float(tip[-1])
        return tip


class SeamProfile:
    """A seeded stationary Gaussian variation along the seam, unit variance.

    Sum of ``modes`` random cosines whose wavenumbers are drawn from the spectrum of an
    exponential correlation ``exp(-|dx| / L)`` (a Cauchy distribution of scale 1/L): the
    random-phase (spectral) method, exact in its correlation as the mode count grows.
    """

    def __init__(self, rng: np.random.Generator, correlation_mm: float, modes: int = 48) -> None:
        """Draw one realisation."""
        self._k = np.abs(rng.standard_cauchy(modes)) / correlation_mm
        self._phase = rng.uniform(0.0, 2.0 * math.pi, modes)
        self._amp = math.sqrt(2.0 / modes)

    def __call__(self, position_mm: float) -> float:
        """Value at seam position ``position_mm``."""
        return float(self._amp * np.cos(self._k * position_mm + self._phase).sum())


class SeamDisturbance:
    """One weld's disturbances along the seam: friction, contact, height, advection."""

    def __init__(self, params: PlantParams, rng: np.random.Generator) -> None:
        """Draw the realisation of one weld from ``rng`` (the weld's own stream)."""
        self.params = params
        self._friction = SeamProfile(rng, params.friction_correlation_mm)
        self._contact = SeamProfile(rng, params.contact_correlation_mm)
        self._height = SeamProfile(rng, params.thickness_correlation_mm)
        # drawn last: the friction, contact and height realisations of a seed stay as they were
        self._advection = SeamProfile(rng, params.advection_correlation_mm)

    def friction_amplitude(self, zone_temperature_c: float) -> float:
        """Relative 1-sigma friction variation at a zone temperature (the plant's own state).

        ``a·exp((T_z − T_ref)/T_e)``, saturating at :data:`MAX_FRICTION_AMPLITUDE` (or at
        ``a`` if that is larger): a friction coefficient that varied by more along one seam
        would be another contact, and an unbounded growth would feed on its own heat.
        """
        p = self.params
        if p.friction_temperature_scale_k <= 0.0:
            return p.friction_variation
        excess_k = zone_temperature_c - p.friction_reference_temperature_c
        growth = math.exp(min(excess_k / p.friction_temperature_scale_k, 50.0))
        ceiling = max(MAX_FRICTION_AMPLITUDE, p.friction_variation)
        return min(p.friction_variation * growth, ceiling)

    def friction_factor(self, position_mm: float, zone_temperature_c: float) -> float:
        """Multiplier of the friction coefficient at ``position_mm`` and ``zone_temperature_c``.

        ``1 + a(T_z)·ξ(x)`` with ``a(T_z)`` from :meth:`friction_amplitude`, kept > 0.2.
        """
        amplitude = self.friction_amplitude(zone_temperature_c)
        return max(1.0 + amplitude * self._friction(position_mm), 0.2)

    def contact_factor(self, position_mm: float) -> float:
        """Multiplier of the zone loss G_b at ``position_mm`` (> 0)."""
        return max(1.0 + self.params.contact_variation * self._contact(position_mm), 0.2)

    def advection_factor(self, position_mm: float) -> float:
        """Multiplier of the advection conductances k_z, k_in at ``position_mm`` (> 0)."""
        return max(1.0 + self.params.advection_variation * self._advection(position_mm), 0.2)

    def height_mm(self, position_mm: float) -> float:
        """Local rise of the sheet surface at ``position_mm``, mm."""
        return self.params.thickness_variation_mm * self._height(position_mm)

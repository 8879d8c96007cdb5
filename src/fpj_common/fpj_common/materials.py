"""The material database: every material number of fpj, with its source (docs/design.md).

One table per material and one row per material combination (``pehd_6082``,
``pa6gf30_6082``, ``ppscf_2024``). The simulated machine (its plant and process
disturbances), the T_J model (fpj_thermal, its FDM and feed-forward), the controllers
(fpj_control, the T_F limit) and the job validation (:mod:`fpj_common.jobs`) all read it;
nothing else holds a material number.

What is here, per material:

* temperature tables of λ(T), ρ(T) and the sensible c_p(T) (the T_J model uses them over
  temperature, the simulator's plant at room temperature, :data:`ROOM_TEMPERATURE_C`);
* the melting of a plastic (peak, range, enthalpy) and the melting range of an aluminium;
* the decomposition temperature of a plastic.

Per combination: the sheet thicknesses, the default set-points, the T_F limits and the
process disturbances along the seam that the simulator's physical plant draws
(:class:`ProcessDisturbances`; the calibrated numbers in :mod:`fpj_common.process_disturbances`,
written by ``scripts/calibrate_plant.py``):

* **T_F limit** ``tool_temperature_limit_c`` = decomposition − :data:`DECOMPOSITION_MARGIN_K`:
  the highest T_F any sample of a weld may show, whatever path a set-point came by;
* **set-point range** ``(ambient, limit − SETPOINT_MARGIN_K]``: what a job, a parameter, a
  set-point topic or the feed-forward may ask for; the margin is the room the control needs
  above its set-point (soft overshoot bound, TMS noise) to stay below the limit.

The paper's own material references ([41]-[43]) are not part of the reference text; where a
value comes from elsewhere, its comment names the source, and an estimate says so.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass

from fpj_common.errors import MaterialError
from fpj_common.process_disturbances import PROCESS_DISTURBANCES

#: ambient (room) temperature T_inf of the paper, degC (sections 4.2 and 7.1)
AMBIENT_C = 22.0
#: temperature of the room-temperature values of Tables A2 / A3 (data sheets: 23 degC)
ROOM_TEMPERATURE_C = 23.0
#: the T_F limit lies this far below the plastic's decomposition temperature, K. It covers
#: the in-tool thermocouple's own tolerance (type K, IEC 60584-1 class 1: ±1.5 K or
#: 0.4 % of T, 1.6 K at 400 degC) and the hotter contact spots under the tool face that the
#: single thermocouple does not see (a few K); a choice, stated in docs/safety.md.
DECOMPOSITION_MARGIN_K = 10.0
#: set-points stay this far below the T_F limit, K: the room T_F needs above its set-point on
#: the physical plant, whose seeded friction variation along the seam drives T_F up to 11.8 K
#: above T_set at the top of the range before either MPC profile can answer it (measured,
#: tests/integration/top_of_range.py, 2 profiles x 7 feed rates x 5 seeds), plus the TMS noise
#: (0.3 K, 4 sigma over a weld's ~7000 samples: 1.2 K) plus reserve. It equals the temperature
#: MPC's ``limit_margin_c`` + its 2 K overshoot bound, so the MPC's soft T_F bound lies at or
#: above T_set + 2 K for every set-point; docs/control.md "T_F limit"
SETPOINT_MARGIN_K = 15.0

_GRID_C = tuple(float(t) for t in range(0, 601, 20))


def _interp(x: float, xs: tuple[float, ...], ys: tuple[float, ...]) -> float:
    """Piecewise-linear ``ys(x)``, held constant beyond the ends (like ``numpy.interp``)."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    k = bisect.bisect_right(xs, x)
    frac = (x - xs[k - 1]) / (xs[k] - xs[k - 1])
    return ys[k - 1] + frac * (ys[k] - ys[k - 1])


@dataclass(frozen=True)
class PropertyTable:
    """λ(T), ρ(T) and the sensible c_p(T) of one material, piecewise linear in T.

    Attributes:
        temperature_c: table temperatures, degC, strictly increasing.
        conductivity_w_m_k: λ, W/(m·K).
        density_kg_m3: ρ, kg/m³.
        specific_heat_j_kg_k: sensible c_p (no latent heat), J/(kg·K).
        source: where the values come from.
    """

    temperature_c: tuple[float, ...]
    conductivity_w_m_k: tuple[float, ...]
    density_kg_m3: tuple[float, ...]
    specific_heat_j_kg_k: tuple[float, ...]
    source: str

    def __post_init__(self) -> None:
        """Validate: >= 2 increasing temperatures, positive finite values of equal length."""
        t = self.temperature_c
        if len(t) < 2 or not all(math.isfinite(x) for x in t):
            msg = f"property table needs >= 2 finite temperatures: {t}"
            raise MaterialError(msg)
        if any(b <= a for a, b in itertools.pairwise(t)):
            msg = f"property table temperatures must increase: {t}"
            raise MaterialError(msg)
        for name in ("conductivity_w_m_k", "density_kg_m3", "specific_heat_j_kg_k"):
            values = getattr(self, name)
            if len(values) != len(t) or not all(math.isfinite(v) and v > 0 for v in values):
                msg = f"property table {name}: need {len(t)} finite values > 0, got {values}"
                raise MaterialError(msg)

    @classmethod
    def from_rows(
        cls, rows: tuple[tuple[float, float, float, float], ...], *, source: str
    ) -> PropertyTable:
        """A table from rows ``(T degC, λ W/(m·K), ρ kg/m³, c_p J/(kg·K))``."""
        t, lam, rho, cp = (tuple(float(v) for v in col) for col in zip(*rows, strict=True))
        return cls(t, lam, rho, cp, source)

    def conductivity_at(self, temperature_c: float) -> float:
        """λ(T), W/(m·K)."""
        return _interp(temperature_c, self.temperature_c, self.conductivity_w_m_k)

    def density_at(self, temperature_c: float) -> float:
        """ρ(T), kg/m³."""
        return _interp(temperature_c, self.temperature_c, self.density_kg_m3)

    def specific_heat_at(self, temperature_c: float) -> float:
        """Sensible c_p(T), J/(kg·K)."""
        return _interp(temperature_c, self.temperature_c, self.specific_heat_j_kg_k)


@dataclass(frozen=True)
class Melting:
    """Melting of a semi-crystalline plastic (the T_J model adds it as an apparent c_p peak).

    Attributes:
        peak_c: DSC melting peak T_m, degC; also the melt-layer criterion of the T_J model.
        latent_heat_j_kg: melting enthalpy of the material as used (composite), J/kg.
        width_k: standard deviation of the (Gaussian) melting peak, K.
        source: where T_m and the enthalpy come from.
    """

    peak_c: float
    latent_heat_j_kg: float
    width_k: float
    source: str

    def __post_init__(self) -> None:
        """Validate."""
        if not (math.isfinite(self.peak_c) and AMBIENT_C < self.peak_c < 700.0):
            msg = f"melting peak must be in ({AMBIENT_C:g}, 700) degC, got {self.peak_c}"
            raise MaterialError(msg)
        if not (math.isfinite(self.latent_heat_j_kg) and self.latent_heat_j_kg >= 0.0):
            msg = f"latent heat must be finite and >= 0 J/kg, got {self.latent_heat_j_kg}"
            raise MaterialError(msg)
        if not (math.isfinite(self.width_k) and self.width_k >= 1.0):
            msg = f"melting peak width must be >= 1 K (resolvable), got {self.width_k}"
            raise MaterialError(msg)

    @property
    def range_c(self) -> tuple[float, float]:
        """Melting range: the peak ± 2 widths (95 % of the enthalpy), degC."""
        return (self.peak_c - 2.0 * self.width_k, self.peak_c + 2.0 * self.width_k)


@dataclass(frozen=True)
class Aluminium:
    """An aluminium alloy sheet material.

    Attributes:
        name: the alloy, e.g. ``EN AW-6082-T6``.
        properties: λ(T), ρ(T), c_p(T).
        melting_range_c: solidus .. liquidus, degC (Table A2); the flow stress is gone at the
            solidus.
        yield_strength_mpa: R_p0.2, N/mm² (Table A2; the middle of a range).
        source: sources of the scalar values.
    """

    name: str
    properties: PropertyTable
    melting_range_c: tuple[float, float]
    yield_strength_mpa: float
    source: str

    @property
    def solidus_c(self) -> float:
        """Lower end of the melting range, degC."""
        return self.melting_range_c[0]


@dataclass(frozen=True)
class Plastic:
    """A thermoplastic joining partner.

    Attributes:
        name: e.g. ``PE-HD``.
        properties: λ(T), ρ(T), sensible c_p(T).
        melting: the melting peak.
        decomposition_temperature_c: onset of thermal degradation in air, degC.
        decomposition_source: where it comes from.
        feedforward_min_c: lowest T_F the feed-forward searches, degC (clearly above T_m, so
            that a melt layer forms; a choice).
    """

    name: str
    properties: PropertyTable
    melting: Melting
    decomposition_temperature_c: float
    decomposition_source: str
    feedforward_min_c: float

    def __post_init__(self) -> None:
        """Validate: ambient < T_m < feed-forward minimum < decomposition."""
        order = (
            AMBIENT_C,
            self.melting.peak_c,
            self.feedforward_min_c,
            self.decomposition_temperature_c,
        )
        if not all(math.isfinite(v) for v in order) or any(
            b <= a for a, b in itertools.pairwise(order)
        ):
            msg = f"{self.name}: need ambient < T_m < feed-forward min < decomposition: {order}"
            raise MaterialError(msg)
        if self.feedforward_min_c >= self.setpoint_max_c:
            msg = f"{self.name}: the feed-forward minimum must lie below the highest set-point"
            raise MaterialError(msg)

    @property
    def tool_temperature_limit_c(self) -> float:
        """Highest T_F a weld on this plastic may ever show: decomposition − margin, degC."""
        return self.decomposition_temperature_c - DECOMPOSITION_MARGIN_K

    @property
    def setpoint_max_c(self) -> float:
        """Highest T_F set-point on this plastic: the T_F limit − the set-point margin, degC."""
        return self.tool_temperature_limit_c - SETPOINT_MARGIN_K


#: how the process-disturbance numbers were obtained (docs/sim.md, "Calibration", step 3)
DISTURBANCE_SOURCE = (
    "friction_variation: calibrated once per combination against the sigma_TF of the paper's "
    "Tables 4-6 with the paper controller profile (scripts/calibrate_plant.py --disturbances, "
    "seed 0, 200 mm seams; geometric mean of paper / simulated sigma_TF, capped at 25 %); "
    "friction correlation length 15 mm, one number for every combination: the shortest of a "
    "scan (2.5-20 mm, paper profile on Table 4) with which the sysid still returns Table 2 "
    "(--friction-correlation-mm, docs/sim.md); the other correlation lengths 20 mm, a little "
    "less than the tool diameter (25 mm, section 3.2); contact, thickness and advection "
    "variation: off (0), the tool's run-out alone gives sigma_Fa of the paper's size "
    "(docs/campaign.md); friction_temperature_scale_k 0 (the variation does not grow with the "
    "zone temperature: with 150 K the paper profile met Tables 5-6, but T_F passed PPS-CF's "
    "limit at the top of its set-point range, docs/sim.md 'How T_e was measured')"
)


@dataclass(frozen=True)
class ProcessDisturbances:
    """Seeded variations along the seam of one material combination (docs/sim.md).

    The paper names them (section 1, ref. [5]): tolerances of tool and workpiece make
    temperature and force vary along the seam. Each is a stationary Gaussian function of the
    seam position with an exponential correlation; an amplitude of 0 switches it off. They are
    properties of the sheets and their surfaces, so they belong to the combination, never to a
    set-point or a table row.

    Attributes:
        friction_variation: relative 1-sigma variation of the friction coefficient (surface
            state, oxide, contamination of the sheet).
        friction_correlation_mm: its correlation length, mm.
        friction_temperature_scale_k: T_e, the zone temperature over which the friction
            variation grows by a factor e, ``a(T_z) = friction_variation·exp((T_z − T_ref) /
            T_e)`` (the same tolerances act more strongly on a hotter, softer sheet over a more
            fluid melt), K; 0 = the same amplitude at every temperature.
        friction_reference_temperature_c: T_ref, the zone temperature at which the amplitude
            is ``friction_variation``, degC (240: Fig. 7's operating point).
        contact_variation: relative 1-sigma variation of the contact to the backing plate
            (sheet-thickness and clamping tolerance), seen by the zone's loss.
        contact_correlation_mm: its correlation length, mm.
        thickness_variation_mm: 1-sigma variation of the sheet surface height (thickness
            tolerance, flatness), seen by the plunge depth, mm.
        thickness_correlation_mm: its correlation length, mm.
        advection_variation: relative 1-sigma variation of the mass per mm of seam that the
            feed carries through the zone and its surroundings (aluminium thickness tolerance,
            width of the heated track), seen by the advection conductances.
        advection_correlation_mm: its correlation length, mm.
        source: how the numbers were obtained.
    """

    friction_variation: float
    friction_correlation_mm: float
    contact_variation: float
    contact_correlation_mm: float
    thickness_variation_mm: float
    thickness_correlation_mm: float
    advection_variation: float = 0.0
    advection_correlation_mm: float = 20.0
    friction_temperature_scale_k: float = 0.0
    friction_reference_temperature_c: float = 240.0
    source: str = DISTURBANCE_SOURCE

    def __post_init__(self) -> None:
        """Validate: amplitudes finite and >= 0, correlation lengths finite and > 0."""
        for name in (
            "friction_variation",
            "contact_variation",
            "thickness_variation_mm",
            "advection_variation",
            "friction_temperature_scale_k",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                msg = f"process disturbance {name} must be finite and >= 0, got {value!r}"
                raise MaterialError(msg)
        for name in (
            "friction_correlation_mm",
            "contact_correlation_mm",
            "thickness_correlation_mm",
            "advection_correlation_mm",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                msg = f"process disturbance {name} must be finite and > 0 mm, got {value!r}"
                raise MaterialError(msg)
        reference = self.friction_reference_temperature_c
        if not (math.isfinite(reference) and AMBIENT_C < reference < 700.0):
            msg = (
                "process disturbance friction_reference_temperature_c must be in "
                f"({AMBIENT_C:g}, 700) degC, got {reference!r}"
            )
            raise MaterialError(msg)

    @classmethod
    def calibrated(cls, combination: str) -> ProcessDisturbances:
        """The calibrated set of ``combination`` (:mod:`fpj_common.process_disturbances`)."""
        try:
            values = PROCESS_DISTURBANCES[combination]
        except KeyError:
            msg = f"no process disturbances calibrated for {combination!r}"
            raise MaterialError(msg) from None
        return cls(**values)

    def amplitudes(self) -> dict[str, float]:
        """The numeric fields (without ``source``), as the generated data module holds them."""
        return {k: float(v) for k, v in vars(self).items() if k != "source"}


@dataclass(frozen=True)
class MaterialCombination:
    """A material combination the machine joins: the sheets, the defaults, the T_F limits.

    Attributes:
        name: ``pehd_6082``, ``pa6gf30_6082`` or ``ppscf_2024``.
        aluminium, aluminium_thickness_mm: the metal sheet (heated side, tool on it).
        plastic, plastic_thickness_mm: the plastic part below it.
        default_temperature_setpoint_c: T_F,set of a job that leaves it NaN, degC.
        default_force_setpoint_n: F_set of a job that leaves it NaN, N.
        source: where the thicknesses and the defaults come from.
        process_disturbances: the variations along the seam (the simulator's plant).
    """

    name: str
    aluminium: Aluminium
    aluminium_thickness_mm: float
    plastic: Plastic
    plastic_thickness_mm: float
    default_temperature_setpoint_c: float
    default_force_setpoint_n: float
    source: str
    process_disturbances: ProcessDisturbances

    def __post_init__(self) -> None:
        """Validate thicknesses and that the default T_set lies in the set-point range."""
        for v in (self.aluminium_thickness_mm, self.plastic_thickness_mm):
            if not (math.isfinite(v) and 0.0 < v <= 50.0):
                msg = f"{self.name}: sheet thickness must be in (0, 50] mm, got {v}"
                raise MaterialError(msg)
        if not self.temperature_setpoint_allowed(self.default_temperature_setpoint_c):
            msg = f"{self.name}: default T_set outside the set-point range"
            raise MaterialError(msg)

    @property
    def description(self) -> str:
        """Human-readable combination, e.g. ``PE-HD 5 mm / EN AW-6082-T6 3 mm``."""
        return (
            f"{self.plastic.name} {self.plastic_thickness_mm:g} mm / "
            f"{self.aluminium.name} {self.aluminium_thickness_mm:g} mm"
        )

    @property
    def tool_temperature_limit_c(self) -> float:
        """Highest T_F a weld may ever show: decomposition less the margin, degC."""
        return self.plastic.tool_temperature_limit_c

    @property
    def temperature_setpoint_range_c(self) -> tuple[float, float]:
        """Open lower, closed upper bound of every T_F set-point: (ambient, limit − margin]."""
        return (AMBIENT_C, self.plastic.setpoint_max_c)

    @property
    def feedforward_range_c(self) -> tuple[float, float]:
        """The T_F range the feed-forward searches: [its minimum, highest set-point], degC."""
        return (self.plastic.feedforward_min_c, self.temperature_setpoint_range_c[1])

    def temperature_setpoint_allowed(self, temperature_c: float) -> bool:
        """Whether a T_F set-point lies in the set-point range."""
        low, high = self.temperature_setpoint_range_c
        return math.isfinite(temperature_c) and low < temperature_c <= high

    def limits_text(self) -> str:
        """The set-point range and the limit in words (for rejection and clamp reasons)."""
        low, high = self.temperature_setpoint_range_c
        return (
            f"{self.plastic.name} allows T_F set-points in ({low:g}, {high:g}] degC "
            f"(above ambient, below decomposition: T_F limit {self.tool_temperature_limit_c:g} "
            f"degC = decomposition {self.plastic.decomposition_temperature_c:g} degC "
            f"- {DECOMPOSITION_MARGIN_K:g} K, set-points {SETPOINT_MARGIN_K:g} K below it)"
        )

    def clamp_temperature_setpoint(self, temperature_c: float) -> tuple[float, str]:
        """A T_F set-point limited to the set-point range, and why ("" when unchanged).

        Above the range (+inf too): the highest set-point. At or below ambient (-inf too):
        NaN, "not set" (the caller falls back to the job's set-point, which is validated).
        NaN stays NaN.
        """
        if math.isnan(temperature_c):
            return temperature_c, ""
        low, high = self.temperature_setpoint_range_c
        if temperature_c > high:
            reason = f"T_F set-point {temperature_c:g} degC clamped to {high:g} degC"
            return high, f"{reason}: {self.limits_text()}"
        if temperature_c <= low:
            reason = f"T_F set-point {temperature_c:g} degC ignored"
            return math.nan, f"{reason}: {self.limits_text()}"
        return temperature_c, ""


# --- aluminium: EN 1999-1-2:2007 (Eurocode 9, part 1-2), section 3.3 -------------------------


def en1999_conductivity_w_m_k(temperature_c: float, *, alloy_series: int) -> float:
    """λ of aluminium alloys, EN 1999-1-2:2007 §3.3.4 (0-500 degC), W/(m·K).

    Series 1000/3000/6000: λ = 0.07·θ + 190; series 2000/4000/5000/7000: λ = 0.1·θ + 140.
    """
    if alloy_series in (1000, 3000, 6000):
        return 0.07 * temperature_c + 190.0
    if alloy_series in (2000, 4000, 5000, 7000):
        return 0.1 * temperature_c + 140.0
    msg = f"no EN 1999-1-2 conductivity for alloy series {alloy_series}"
    raise MaterialError(msg)


def en1999_specific_heat_j_kg_k(temperature_c: float) -> float:
    """c_p of aluminium alloys, EN 1999-1-2:2007 §3.3.3: c = 0.41·θ + 903 J/(kg·K)."""
    return 0.41 * temperature_c + 903.0


def en1999_thermal_strain(temperature_c: float) -> float:
    """Thermal elongation Δl/l of aluminium alloys, EN 1999-1-2:2007 §3.3.1.1 (0-500 degC)."""
    t = temperature_c
    return 0.1e-7 * t * t + 22.5e-6 * t - 4.5e-4


def en1999_table(*, alloy_series: int, density_20c_kg_m3: float) -> PropertyTable:
    """λ, c_p of EN 1999-1-2 and ρ(T) = ρ_20·((1 + ε(20)) / (1 + ε(T)))³, 0-600 degC.

    ρ_20 from the paper's Table A2; ε from :func:`en1999_thermal_strain`. Held constant above
    600 degC (the sheets never get there: the plastics decompose far below).
    """
    rho = tuple(
        density_20c_kg_m3
        * ((1.0 + en1999_thermal_strain(20.0)) / (1.0 + en1999_thermal_strain(t))) ** 3
        for t in _GRID_C
    )
    return PropertyTable(
        temperature_c=_GRID_C,
        conductivity_w_m_k=tuple(
            en1999_conductivity_w_m_k(t, alloy_series=alloy_series) for t in _GRID_C
        ),
        density_kg_m3=rho,
        specific_heat_j_kg_k=tuple(en1999_specific_heat_j_kg_k(t) for t in _GRID_C),
        source=(
            "EN 1999-1-2:2007 (Eurocode 9) section 3.3: lambda, c_p, thermal strain; "
            "rho_20 from Meyer et al. 2021 Table A2"
        ),
    )


# EN 1999-1-2 gives lambda(20) = 191 W/(m K) for the 6000 series, above Table A2's 150-185
# for 6082-T6; the Eurocode formula is kept because it is the only lambda(T) available.
EN_AW_6082_T6 = Aluminium(
    name="EN AW-6082-T6",
    properties=en1999_table(alloy_series=6000, density_20c_kg_m3=2700.0),
    melting_range_c=(585.0, 650.0),
    yield_strength_mpa=280.0,
    source="Meyer et al. 2021 Table A2: rho 2.70 g/cm3, melting 585-650 degC, R_p0.2 240-320",
)
EN_AW_2024_T3 = Aluminium(
    name="EN AW-2024-T3",
    properties=en1999_table(alloy_series=2000, density_20c_kg_m3=2770.0),
    melting_range_c=(505.0, 640.0),
    yield_strength_mpa=290.0,
    source="Meyer et al. 2021 Table A2: rho 2.77 g/cm3, melting 505-640 degC, R_p0.2 290",
)

# --- steel backing plate: constants, eq. (26)-(28) -------------------------------------------

STEEL_BACKING_PLATE = PropertyTable(
    temperature_c=(0.0, 800.0),
    conductivity_w_m_k=(49.8, 49.8),  # eq. (28)
    density_kg_m3=(7850.0, 7850.0),  # eq. (26)
    specific_heat_j_kg_k=(486.0, 486.0),  # eq. (27)
    source="Meyer et al. 2021 eq. (26)-(28), constant",
)

# --- plastics ---------------------------------------------------------------------------------
# Rows: (T degC, lambda W/(m K), rho kg/m3, sensible c_p J/(kg K)).

# PE-HD. rho(23) = 960 and lambda(23) = 0.38 from the paper's Table A3; solid-state expansion
# from its linear coefficient 1.8e-4 1/K (volumetric 5.4e-4 1/K) up to the melt; melt density
# 0.78 g/cm3 at 140 degC falling 5e-4 g/cm3/K (typical HDPE melt PVT at 1 bar, e.g. Zoller &
# Walsh, "Standard pressure-volume-temperature data for polymers", 1995). lambda falls with T
# and drops across melting (trend of dos Santos et al., Polymer Testing 32 (2013) 987-994) to
# about 0.25 in the melt. Sensible c_p 1.9 -> 2.7 kJ/(kg K) spans the NETZSCH polymer database
# range for PE-HD (1.8-2.7 J/(g K)); melting peak 133 degC, 201 J/g (NETZSCH DSC, PE-HD).
PE_HD = Plastic(
    name="PE-HD",
    properties=PropertyTable.from_rows(
        (
            (0.0, 0.39, 965.0, 1800.0),
            (23.0, 0.38, 960.0, 1900.0),
            (60.0, 0.36, 941.0, 2050.0),
            (100.0, 0.33, 921.0, 2250.0),
            (125.0, 0.30, 909.0, 2400.0),
            (140.0, 0.25, 780.0, 2500.0),
            (200.0, 0.25, 750.0, 2600.0),
            (300.0, 0.24, 700.0, 2700.0),
            (800.0, 0.24, 700.0, 2700.0),
        ),
        source="Meyer et al. 2021 Table A3; NETZSCH polymer database; dos Santos et al. 2013",
    ),
    melting=Melting(
        peak_c=133.0,
        latent_heat_j_kg=201e3,
        width_k=4.0,
        source="NETZSCH polymer database, PE-HD DSC 2nd heating: peak 133 degC, 201 J/g",
    ),
    # In air (FPJ runs in air) PE-HD degrades thermo-oxidatively long before its TGA mass
    # loss (about 400 degC in nitrogen): Andersson & Wesslen (Degradation of LDPE, LLDPE and
    # HDPE in film extrusion, TAPPI 2001) find surface oxidation dominating above 280 degC
    # melt temperature; 300 degC is the usual processing ceiling of PE-HD.
    decomposition_temperature_c=300.0,
    decomposition_source=(
        "thermo-oxidative degradation in air: dominating above 280 degC (Andersson & Wesslen, "
        "HDPE film extrusion); 300 degC processing ceiling"
    ),
    feedforward_min_c=150.0,
)

# PA6-GF30. rho(23) = 1360 and lambda(23) = 0.41 from the paper's Table A3; expansion from its
# linear coefficient 0.6e-4 1/K (volumetric 1.8e-4 1/K), melt about 8 % lighter. Sensible c_p
# by the rule of mixtures of PA6 (1.59-1.70 J/(g K) at room temperature, NETZSCH polymer
# database, rising to about 2.6 in the melt) and E-glass (0.80 rising to 1.1 J/(g K)), 70/30
# by mass. Melting: PA6 peak 223 degC (NETZSCH DSC); enthalpy 70 J/g of the matrix (about 37 %
# crystallinity of the 190 J/g database value) times the matrix mass fraction 0.7 = 49 J/g.
PA6_GF30 = Plastic(
    name="PA6-GF30",
    properties=PropertyTable.from_rows(
        (
            (0.0, 0.41, 1362.0, 1330.0),
            (23.0, 0.41, 1360.0, 1350.0),
            (100.0, 0.40, 1341.0, 1550.0),
            (200.0, 0.38, 1317.0, 1800.0),
            (230.0, 0.34, 1250.0, 1950.0),
            (300.0, 0.33, 1230.0, 2050.0),
            (800.0, 0.33, 1230.0, 2050.0),
        ),
        source="Meyer et al. 2021 Table A3; NETZSCH polymer database; rule of mixtures",
    ),
    melting=Melting(
        peak_c=223.0,
        latent_heat_j_kg=49e3,
        width_k=5.0,
        source="NETZSCH polymer database (PA6 peak 223 degC); 70 J/g matrix x 0.7 (estimate)",
    ),
    # PA6 loses mass from about 350-400 degC (TGA); in air its melt yellows and degrades above
    # about 300-310 degC (the processing ceiling of PA6 grades), so 350 degC is the short-time
    # limit of a friction-heated surface; the paper's PA6-GF30 welds ran at up to 290 degC.
    decomposition_temperature_c=350.0,
    decomposition_source=(
        "PA6 TGA onset of mass loss 350-400 degC; short-time ceiling 350 degC (paper's welds "
        "up to 290 degC, Table 5)"
    ),
    feedforward_min_c=235.0,
)

# PPS-CF. rho(23) = 1550 from the paper's Table A3, which gives no lambda. Section 6.2 says the
# PPS-CF "has a significantly lower thermal conductivity" than the PE-HD (0.38 W/(m K)).
# Through the thickness of a laminate the heat crosses resin-rich layers in series with the
# fibres, so the matrix dominates: lambda = 0.30 W/(m K), the neat PPS value (NETZSCH "thermal
# properties of polymers": 0.23-0.31; Solvay Ryton PPS thermal properties: 0.29). A fibre
# bonus (0.45, an earlier estimate here) would contradict section 6.2. The slight rise to the
# glass transition and the drop in the melt follow the PE-HD / PA6 trends (estimate). Sensible
# c_p by the rule of mixtures of PPS (about 1.1 J/(g K) at room temperature, rising in the
# melt) and carbon fibre (0.7 rising to 1.1 J/(g K)), 43/57 by mass. Melting: PPS 285-290 degC
# (same NETZSCH table), 40 J/g of the matrix x 0.43 = 17 J/g (estimate).
PPS_CF = Plastic(
    name="PPS-CF",
    properties=PropertyTable.from_rows(
        (
            (0.0, 0.30, 1552.0, 850.0),
            (23.0, 0.30, 1550.0, 880.0),
            (100.0, 0.305, 1540.0, 1000.0),
            (200.0, 0.31, 1527.0, 1150.0),
            (280.0, 0.305, 1515.0, 1280.0),
            (300.0, 0.29, 1490.0, 1320.0),
            (400.0, 0.29, 1475.0, 1400.0),
            (800.0, 0.29, 1475.0, 1400.0),
        ),
        source=(
            "Meyer et al. 2021 Table A3 (rho) and section 6.2 (lambda below PE-HD's); NETZSCH "
            "polymer tables and Solvay Ryton PPS (matrix lambda 0.29-0.31); rule of mixtures"
        ),
    ),
    melting=Melting(
        peak_c=285.0,
        latent_heat_j_kg=17e3,
        width_k=4.0,
        source="NETZSCH thermal properties of polymers (PPS 285-290 degC); 40 J/g x 0.43 "
        "(estimate)",
    ),
    # PPS loses mass from about 450-500 degC (TGA, Li et al., J. Appl. Polym. Sci. 2001,
    # high-resolution TG of PPS in four atmospheres); in air it cross-links and oxidises in
    # the melt well below that, so the ceiling is 420 degC; the paper's welds ran at 340 degC.
    decomposition_temperature_c=420.0,
    decomposition_source=(
        "PPS TGA onset 450-500 degC (Li et al. 2001); 420 degC short-time ceiling in air "
        "(paper's welds up to 340 degC, Table 6)"
    ),
    feedforward_min_c=295.0,
)

_PAPER = "Meyer et al. 2021: section 6 / Tables 4-6 (thicknesses, T_set, F_set)"

COMBINATIONS: dict[str, MaterialCombination] = {
    c.name: c
    for c in (
        MaterialCombination(
            name="pehd_6082",
            aluminium=EN_AW_6082_T6,
            aluminium_thickness_mm=3.0,
            plastic=PE_HD,
            plastic_thickness_mm=5.0,
            default_temperature_setpoint_c=240.0,  # Fig. 7
            default_force_setpoint_n=2000.0,
            source=_PAPER,
            process_disturbances=ProcessDisturbances.calibrated("pehd_6082"),
        ),
        MaterialCombination(
            name="pa6gf30_6082",
            aluminium=EN_AW_6082_T6,
            aluminium_thickness_mm=3.0,
            plastic=PA6_GF30,
            plastic_thickness_mm=5.0,
            default_temperature_setpoint_c=260.0,  # Table 5
            default_force_setpoint_n=2000.0,
            source=_PAPER,
            process_disturbances=ProcessDisturbances.calibrated("pa6gf30_6082"),
        ),
        MaterialCombination(
            name="ppscf_2024",
            aluminium=EN_AW_2024_T3,
            aluminium_thickness_mm=2.0,
            plastic=PPS_CF,
            plastic_thickness_mm=2.17,
            default_temperature_setpoint_c=300.0,  # Table 6
            default_force_setpoint_n=2500.0,
            source=_PAPER,
            process_disturbances=ProcessDisturbances.calibrated("ppscf_2024"),
        ),
    )
}


def get_combination(name: str) -> MaterialCombination:
    """The material combination called ``name``.

    Raises:
        MaterialError: ``name`` is not a known combination.
    """
    try:
        return COMBINATIONS[name]
    except KeyError:
        msg = f"unknown material {name!r} (known: {', '.join(sorted(COMBINATIONS))})"
        raise MaterialError(msg) from None

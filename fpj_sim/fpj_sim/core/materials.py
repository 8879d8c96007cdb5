"""Material presets of the simulated machine (docs/design.md, "Material presets").

Every material number comes from the material database :mod:`fpj_common.materials` (sheet
thicknesses, ρ, c_p, λ at room temperature, melting, decomposition, set-point ranges, defaults);
this module adds only the plant: eq. (7)'s parameters and the tool / aluminium mechanics.

PE-HD 5 mm / EN AW-6082-T6 3 mm uses Table 2 of Meyer et al. 2021 exactly. The thermal plant
of the two other combinations is derived from the reference by the structure of eq. (8)-(9):
``c1 = a / G``, ``c3 ∝ C / G``, ``tau = C / G`` with ``G`` the loss conductance and ``C`` the
heated thermal mass per unit area of the stack; ``c2`` (a ratio of conductances) and ``c4``
(the fitted ambient factor) are kept. docs/sim.md gives the derivation with numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from fpj_common import materials as db
from fpj_sim.errors import ConfigError, UnknownMaterialError

#: ambient (room) temperature T_inf of the paper, degC (section 4.2; the database's)
AMBIENT_C = db.AMBIENT_C
#: tool diameter of all presets, mm (section 3.2)
TOOL_DIAMETER_MM = 25.0
#: lateral spreading length of the heat in the aluminium sheet, m (two tool diameters)
SPREADING_LENGTH_M = 0.05


@dataclass(frozen=True)
class ThermalPlantParams:
    """Parameters of eq. (7): ``tau dT_F/dt = c1 P + c2 v + c3 v^2 + c4 T_inf - T_F``.

    Attributes:
        c1_c_per_w: gain of the friction power, degC/W (> 0).
        c2_c_min_per_mm: linear feed-rate term, degC·min/mm.
        c3_c_min2_per_mm2: quadratic feed-rate term, degC·min²/mm².
        c4: factor of the ambient temperature (> 0).
        tau_s: time constant, s (> 0).
    """

    c1_c_per_w: float
    c2_c_min_per_mm: float
    c3_c_min2_per_mm2: float
    c4: float
    tau_s: float

    def __post_init__(self) -> None:
        values = (self.c1_c_per_w, self.c2_c_min_per_mm, self.c3_c_min2_per_mm2, self.c4)
        if not all(math.isfinite(v) for v in (*values, self.tau_s)):
            msg = f"thermal plant parameters must be finite: {self}"
            raise ConfigError(msg)
        if self.c1_c_per_w <= 0 or self.c4 <= 0 or self.tau_s <= 0:
            msg = f"c1, c4 and tau must be positive (section 4.2): {self}"
            raise ConfigError(msg)


#: Table 2 of Meyer et al. 2021 (PE-HD on EN AW-6082-T6)
TABLE2 = ThermalPlantParams(
    c1_c_per_w=0.250,
    c2_c_min_per_mm=-0.534,
    c3_c_min2_per_mm2=3.502e-4,
    c4=10.813,
    tau_s=10.096,
)


@dataclass(frozen=True)
class Layer:
    """One sheet of the stack.

    Attributes:
        name: material name.
        thickness_mm: sheet thickness, mm.
        density_kg_m3: density, kg/m³ (the database at room temperature).
        specific_heat_j_kg_k: specific heat capacity, J/(kg·K) (idem).
        conductivity_w_m_k: thermal conductivity, W/(m·K) (idem).
    """

    name: str
    thickness_mm: float
    density_kg_m3: float
    specific_heat_j_kg_k: float
    conductivity_w_m_k: float

    def __post_init__(self) -> None:
        values = (
            self.thickness_mm,
            self.density_kg_m3,
            self.specific_heat_j_kg_k,
            self.conductivity_w_m_k,
        )
        if not all(math.isfinite(v) and v > 0 for v in values):
            msg = f"layer {self.name!r}: every property must be finite and positive: {self}"
            raise ConfigError(msg)

    @property
    def diffusivity_m2_s(self) -> float:
        """Thermal diffusivity ``lambda / (rho c_p)``, m²/s (eq. (23))."""
        return self.conductivity_w_m_k / (self.density_kg_m3 * self.specific_heat_j_kg_k)


@dataclass(frozen=True)
class Aluminium:
    """The aluminium sheet: its layer, the softening range and the yield strength.

    Attributes:
        layer: thermal properties and thickness.
        solidus_c: lower end of the melting range, degC (Table A2): the flow stress is gone.
        yield_strength_mpa: R_p0.2, N/mm² (Table A2, middle of the range).
    """

    layer: Layer
    solidus_c: float
    yield_strength_mpa: float

    def __post_init__(self) -> None:
        if not self.solidus_c > AMBIENT_C + 100.0 or not self.yield_strength_mpa > 0:
            msg = f"aluminium {self.layer.name!r}: bad solidus or yield strength: {self}"
            raise ConfigError(msg)


@dataclass(frozen=True)
class Plastic:
    """The plastic sheet: its layer and the temperatures that bound T_set.

    Attributes:
        layer: thermal properties and thickness.
        melting_temperature_c: melting peak T_m, degC (the database's).
        decomposition_temperature_c: onset of thermal degradation, degC (the database's; the
            T_F limit and the set-point range lie below it, :class:`MaterialPreset`).
    """

    layer: Layer
    melting_temperature_c: float
    decomposition_temperature_c: float

    def __post_init__(self) -> None:
        if not AMBIENT_C < self.melting_temperature_c < self.decomposition_temperature_c:
            msg = f"plastic {self.layer.name!r}: need ambient < T_m < T_decomposition: {self}"
            raise ConfigError(msg)


@dataclass(frozen=True)
class Mechanics:
    """Friction and stiffness of the tool on the aluminium surface.

    Attributes:
        friction_coefficient_cold: mu at ambient temperature (before softening).
        softening_exponent: m of the softening law ``1 - T*^m`` (Johnson-Cook form).
        stiffness_cold_n_per_mm: static force per mm of plunge depth at ambient, N/mm.
        minimum_softening: floor of the softening factor (the tool never floats freely).
    """

    friction_coefficient_cold: float
    softening_exponent: float
    stiffness_cold_n_per_mm: float
    minimum_softening: float = 0.05

    def __post_init__(self) -> None:
        ok = (
            self.friction_coefficient_cold > 0
            and self.softening_exponent > 0
            and self.stiffness_cold_n_per_mm > 0
            and 0 < self.minimum_softening < 1
        )
        if not ok:
            msg = f"mechanics parameters out of range: {self}"
            raise ConfigError(msg)


@dataclass(frozen=True)
class MaterialPreset:
    """One material combination: the thermal plant, the sheets, mechanics, set-point range.

    Attributes:
        name: preset name (``pehd_6082``, ``pa6gf30_6082``, ``ppscf_2024``).
        description: human-readable combination.
        aluminium: the metal sheet.
        plastic: the plastic sheet.
        thermal: eq. (7) parameters of the plant.
        mechanics: friction and stiffness.
        default_temperature_setpoint_c: T_F,set used when a job leaves it NaN, degC.
        default_force_setpoint_n: F_set used when a job leaves it NaN, N.
        combination: the database entry the preset is built from.
    """

    name: str
    description: str
    aluminium: Aluminium
    plastic: Plastic
    thermal: ThermalPlantParams
    mechanics: Mechanics
    default_temperature_setpoint_c: float
    default_force_setpoint_n: float
    combination: db.MaterialCombination

    def __post_init__(self) -> None:
        if not self.temperature_setpoint_allowed(self.default_temperature_setpoint_c):
            msg = f"preset {self.name!r}: default T_set outside the plastic's range"
            raise ConfigError(msg)

    @property
    def temperature_setpoint_range_c(self) -> tuple[float, float]:
        """Open lower, closed upper bound of T_F,set, degC (the database's)."""
        return self.combination.temperature_setpoint_range_c

    @property
    def tool_temperature_limit_c(self) -> float:
        """Highest T_F a weld may show: decomposition less the margin, degC (the database's)."""
        return self.combination.tool_temperature_limit_c

    def temperature_setpoint_allowed(self, temperature_c: float) -> bool:
        """Whether a T_F set-point lies in the database's set-point range."""
        return self.combination.temperature_setpoint_allowed(temperature_c)


def heat_capacity_per_area(
    aluminium: Layer, plastic: Layer, *, penetration_time_s: float = TABLE2.tau_s
) -> float:
    """Heated thermal mass per unit area C of the stack, J/(m²·K) (``m c_p`` of eq. (9)).

    The whole aluminium sheet heats (it conducts well); the plastic only to the thermal
    penetration depth ``sqrt(alpha t)`` over the plant's time scale (at most its thickness).

    Args:
        aluminium: the metal sheet.
        plastic: the plastic sheet.
        penetration_time_s: the time scale of the penetration depth, s (Table 2's tau).
    """
    metal = aluminium.density_kg_m3 * aluminium.specific_heat_j_kg_k * aluminium.thickness_mm
    depth_m = min(
        math.sqrt(plastic.diffusivity_m2_s * penetration_time_s), plastic.thickness_mm * 1e-3
    )
    return metal * 1e-3 + plastic.density_kg_m3 * plastic.specific_heat_j_kg_k * depth_m


def plastic_conductance_per_area(plastic: Layer, *, contact_time_s: float = TABLE2.tau_s) -> float:
    """Mean conductance of the plastic sheet onto the cold backing plate, W/(m²·K).

    The paper's eq. (8) loses heat "by conduction from the stir zone to the backing plate"
    through the plastic, the backing plate at room temperature (section 4.1). Over the plant's
    time scale the plastic is not in steady conduction: the heat penetrates ``sqrt(alpha t)``
    (the same depth :func:`heat_capacity_per_area` heats), which is 1.5 mm against 5 mm of
    PE-HD. This is the time-mean surface heat flux per kelvin of a slab of thickness ``L``
    whose face steps by ``dT`` at ``t = 0`` while its back stays cold (Carslaw & Jaeger,
    section 3.4, the series of the surface flux integrated over ``[0, t]``)::

        G = (lambda / L) (1 + 1/(3 Fo) - 2/(pi^2 Fo) sum_n exp(-n^2 pi^2 Fo) / n^2),
        Fo = alpha t / L^2

    It tends to the semi-infinite solid's ``2 lambda / sqrt(pi alpha t)`` for a thick sheet
    (small ``Fo``) and to the steady ``lambda / L`` for a thin one.

    Args:
        plastic: the plastic sheet.
        contact_time_s: the time over which the face is hot, s (Table 2's tau).

    Raises:
        ConfigError: a non-positive contact time.
    """
    if not contact_time_s > 0.0:
        msg = f"contact time must be positive, got {contact_time_s!r} s"
        raise ConfigError(msg)
    thickness_m = plastic.thickness_mm * 1e-3
    fourier = plastic.diffusivity_m2_s * contact_time_s / thickness_m**2
    rate = math.pi**2 * fourier
    terms = math.ceil(math.sqrt(60.0 / rate)) + 1
    tail = sum(math.exp(-(n**2) * rate) / n**2 for n in range(1, terms + 1))
    factor = 1.0 + 1.0 / (3.0 * fourier) - 2.0 * tail / rate
    return plastic.conductivity_w_m_k / thickness_m * factor


def loss_conductance_per_area(
    aluminium: Layer, plastic: Layer, *, spreading_length_m: float = SPREADING_LENGTH_M
) -> float:
    """Loss conductance per unit area G of the friction zone, W/(m²·K) (eq. (8) denominator).

    Lateral spreading in the aluminium sheet (``lambda_Al t_Al / L^2``) plus conduction
    through the plastic to the cold backing plate (:func:`plastic_conductance_per_area`, the
    backing plate stays at room temperature, section 4.1).

    Args:
        aluminium: the metal sheet.
        plastic: the plastic sheet.
        spreading_length_m: the lateral spreading length in the aluminium, m.
    """
    spreading = (
        aluminium.conductivity_w_m_k * aluminium.thickness_mm * 1e-3 / spreading_length_m**2
    )
    return spreading + plastic_conductance_per_area(plastic)


def derive_thermal_params(
    reference: ThermalPlantParams,
    reference_stack: tuple[Layer, Layer],
    stack: tuple[Layer, Layer],
) -> ThermalPlantParams:
    """Scale eq. (7)'s parameters from a reference stack to another one by eq. (8)-(9).

    ``c1 = a/G`` scales with ``G_ref/G``; ``c3 ∝ rho c_p / G`` and ``tau = C/G`` scale with
    ``(C/C_ref)(G_ref/G)``; ``c2`` (a ratio of conductances times q) and ``c4`` stay.

    Args:
        reference: parameters identified on the reference stack (Table 2).
        reference_stack: (aluminium, plastic) of the reference.
        stack: (aluminium, plastic) of the new combination.

    Returns:
        The derived parameters.
    """
    g_ratio = loss_conductance_per_area(*reference_stack) / loss_conductance_per_area(*stack)
    c_ratio = heat_capacity_per_area(*stack) / heat_capacity_per_area(*reference_stack)
    return ThermalPlantParams(
        c1_c_per_w=reference.c1_c_per_w * g_ratio,
        c2_c_min_per_mm=reference.c2_c_min_per_mm,
        c3_c_min2_per_mm2=reference.c3_c_min2_per_mm2 * c_ratio * g_ratio,
        c4=reference.c4,
        tau_s=reference.tau_s * c_ratio * g_ratio,
    )


def _layer(name: str, properties: db.PropertyTable, thickness_mm: float) -> Layer:
    """A sheet with the database's properties at room temperature (Tables A2 / A3)."""
    t = db.ROOM_TEMPERATURE_C
    return Layer(
        name,
        thickness_mm,
        properties.density_at(t),
        properties.specific_heat_at(t),
        properties.conductivity_at(t),
    )


def _aluminium(material: db.Aluminium, thickness_mm: float) -> Aluminium:
    return Aluminium(
        layer=_layer(material.name, material.properties, thickness_mm),
        solidus_c=material.solidus_c,
        yield_strength_mpa=material.yield_strength_mpa,
    )


def _plastic(material: db.Plastic, thickness_mm: float) -> Plastic:
    return Plastic(
        _layer(material.name, material.properties, thickness_mm),
        material.melting.peak_c,
        material.decomposition_temperature_c,
    )


_COMBINATIONS = db.COMBINATIONS
AW6082_T6 = _aluminium(db.EN_AW_6082_T6, _COMBINATIONS["pehd_6082"].aluminium_thickness_mm)
AW2024_T3 = _aluminium(db.EN_AW_2024_T3, _COMBINATIONS["ppscf_2024"].aluminium_thickness_mm)
PE_HD = _plastic(db.PE_HD, _COMBINATIONS["pehd_6082"].plastic_thickness_mm)
PA6_GF30 = _plastic(db.PA6_GF30, _COMBINATIONS["pa6gf30_6082"].plastic_thickness_mm)
PPS_CF = _plastic(db.PPS_CF, _COMBINATIONS["ppscf_2024"].plastic_thickness_mm)

#: mu at ambient so that M = 25 N·m at F_a = 2000 N and 240 degC on EN AW-6082-T6 (Fig. 6)
_MU_COLD_6082 = 1.5 / (1.0 - ((240.0 - AMBIENT_C) / (585.0 - AMBIENT_C)) ** 2)
#: static stiffness at ambient on EN AW-6082-T6, N/mm (about 2000 N at 0.4 mm and 240 degC)
_STIFFNESS_COLD_6082 = 5900.0


def _mechanics(aluminium: Aluminium) -> Mechanics:
    """Tool/aluminium mechanics; stiffness scales with the yield strength (indentation)."""
    return Mechanics(
        friction_coefficient_cold=_MU_COLD_6082,
        softening_exponent=2.0,
        stiffness_cold_n_per_mm=_STIFFNESS_COLD_6082
        * aluminium.yield_strength_mpa
        / AW6082_T6.yield_strength_mpa,
    )


def _preset(combination: db.MaterialCombination) -> MaterialPreset:
    aluminium = _aluminium(combination.aluminium, combination.aluminium_thickness_mm)
    plastic = _plastic(combination.plastic, combination.plastic_thickness_mm)
    reference_stack = (AW6082_T6.layer, PE_HD.layer)
    stack = (aluminium.layer, plastic.layer)
    thermal = (
        TABLE2
        if stack == reference_stack
        else derive_thermal_params(TABLE2, reference_stack, stack)
    )
    return MaterialPreset(
        name=combination.name,
        description=combination.description,
        aluminium=aluminium,
        plastic=plastic,
        thermal=thermal,
        mechanics=_mechanics(aluminium),
        default_temperature_setpoint_c=combination.default_temperature_setpoint_c,
        default_force_setpoint_n=combination.default_force_setpoint_n,
        combination=combination,
    )


PRESETS: dict[str, MaterialPreset] = {name: _preset(c) for name, c in _COMBINATIONS.items()}


def get_preset(name: str) -> MaterialPreset:
    """The preset called ``name``.

    Raises:
        UnknownMaterialError: ``name`` is not a preset.
    """
    try:
        return PRESETS[name]
    except KeyError:
        msg = f"unknown material {name!r} (known: {', '.join(sorted(PRESETS))})"
        raise UnknownMaterialError(msg) from None


def with_thermal(preset: MaterialPreset, thermal: ThermalPlantParams) -> MaterialPreset:
    """A copy of ``preset`` with other plant parameters (tests, model-mismatch studies)."""
    return replace(preset, thermal=thermal)

"""Temperature-dependent material data and the layer stacks of the machine's presets.

Section 7.1 of Meyer et al. (2021): aluminium sheet, plastic joining partner and steel backing
plate, each a flat layer with temperature-dependent λ(T), ρ(T), c_p(T) (the steel constant,
eq. (26)-(28)). Melting of the plastic is added as an apparent c_p peak (latent heat), which
the paper does not model; it can be switched off per stack.

Every table below names its source. The paper's own references for the material models
([41]-[43]) are not part of the reference text, so the data are taken from the open sources
named at each table; where a value is an estimate, the comment says so (see docs/thermal.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fpj_thermal.errors import MaterialError

#: initial and ambient temperature of every layer, degC (section 7.1)
INITIAL_TEMPERATURE_C = 22.0
#: thickness of the steel backing plate, mm (choice, see docs/thermal.md "Backing plate")
BACKING_PLATE_THICKNESS_MM = 20.0
#: default number of cells per layer (section 7.1: "50 individual differences")
DEFAULT_CELLS_PER_LAYER = 50

_GRID_C = tuple(float(t) for t in range(0, 801, 20))


@dataclass(frozen=True)
class Melting:
    """Melting of a semi-crystalline plastic as a Gaussian apparent c_p peak.

    Attributes:
        temperature_c: melting (peak) temperature T_m, degC; also the melt-layer criterion.
        latent_heat_j_kg: melting enthalpy of the material as used (composite), J/kg.
        width_k: standard deviation of the Gaussian peak, K.
        source: where T_m and the enthalpy come from.
    """

    temperature_c: float
    latent_heat_j_kg: float
    width_k: float
    source: str

    def __post_init__(self) -> None:
        """Validate."""
        if not (math.isfinite(self.temperature_c) and 0.0 < self.temperature_c < 700.0):
            msg = f"melting temperature must be in (0, 700) degC, got {self.temperature_c}"
            raise MaterialError(msg)
        if not (math.isfinite(self.latent_heat_j_kg) and self.latent_heat_j_kg >= 0.0):
            msg = f"latent heat must be finite and >= 0 J/kg, got {self.latent_heat_j_kg}"
            raise MaterialError(msg)
        if not (math.isfinite(self.width_k) and self.width_k >= 1.0):
            msg = f"melting peak width must be >= 1 K (resolvable), got {self.width_k}"
            raise MaterialError(msg)


def apparent_heat_capacity_peak_j_kgk(temperature_c: ArrayLike, melting: Melting) -> NDArray:
    """Latent heat spread over a Gaussian around T_m, J/(kg·K); integrates to the latent heat."""
    t = np.asarray(temperature_c, dtype=float)
    z = (t - melting.temperature_c) / melting.width_k
    return (
        melting.latent_heat_j_kg
        / (melting.width_k * math.sqrt(2.0 * math.pi))
        * np.exp(-0.5 * z * z)
    )


@dataclass(frozen=True)
class Material:
    """A material as piecewise-linear tables over temperature (held constant beyond the ends).

    Attributes:
        name: short name.
        temperature_c: table temperatures, degC, strictly increasing.
        conductivity_w_mk: λ(T), W/(m·K).
        density_kg_m3: ρ(T), kg/m³.
        specific_heat_j_kgk: sensible c_p(T) without latent heat, J/(kg·K).
        source: where the tables come from.
        melting: melting of a plastic (None for metals).
        tool_temperature_range_c: allowed T_F set-points for a plastic, degC (feed-forward).
    """

    name: str
    temperature_c: tuple[float, ...]
    conductivity_w_mk: tuple[float, ...]
    density_kg_m3: tuple[float, ...]
    specific_heat_j_kgk: tuple[float, ...]
    source: str
    melting: Melting | None = None
    tool_temperature_range_c: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        """Validate the tables."""
        t = np.asarray(self.temperature_c, dtype=float)
        if t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
            msg = f"{self.name}: temperature table must be >= 2 increasing finite values"
            raise MaterialError(msg)
        for label, values in (
            ("conductivity", self.conductivity_w_mk),
            ("density", self.density_kg_m3),
            ("specific heat", self.specific_heat_j_kgk),
        ):
            v = np.asarray(values, dtype=float)
            if v.shape != t.shape or not np.all(np.isfinite(v)) or np.any(v <= 0.0):
                msg = f"{self.name}: {label} table must have {t.size} finite values > 0"
                raise MaterialError(msg)
        rng = self.tool_temperature_range_c
        if rng is not None and not (math.isfinite(rng[0]) and rng[0] < rng[1] < 700.0):
            msg = f"{self.name}: tool temperature range must be (low < high < 700), got {rng}"
            raise MaterialError(msg)

    def conductivity(self, temperature_c: ArrayLike) -> NDArray:
        """λ(T), W/(m·K)."""
        return np.interp(temperature_c, self.temperature_c, self.conductivity_w_mk)

    def density(self, temperature_c: ArrayLike) -> NDArray:
        """ρ(T), kg/m³."""
        return np.interp(temperature_c, self.temperature_c, self.density_kg_m3)

    def specific_heat(self, temperature_c: ArrayLike, *, latent_heat: bool = True) -> NDArray:
        """c_p(T), J/(kg·K); with ``latent_heat`` the apparent melting peak is added."""
        cp = np.interp(temperature_c, self.temperature_c, self.specific_heat_j_kgk)
        if latent_heat and self.melting is not None:
            cp = cp + apparent_heat_capacity_peak_j_kgk(temperature_c, self.melting)
        return cp

    def volumetric_heat_capacity(
        self, temperature_c: ArrayLike, *, latent_heat: bool = True
    ) -> NDArray:
        """ρ(T)·c_p(T), J/(m³·K), the factor of ∂T/∂t in eq. (21)."""
        return self.density(temperature_c) * self.specific_heat(
            temperature_c, latent_heat=latent_heat
        )

    def diffusivity(self, temperature_c: ArrayLike, *, latent_heat: bool = False) -> NDArray:
        """α(T) = λ(T) / (ρ(T)·c_p(T)), m²/s, eq. (23)."""
        return self.conductivity(temperature_c) / self.volumetric_heat_capacity(
            temperature_c, latent_heat=latent_heat
        )


# --- aluminium: EN 1999-1-2:2007 (Eurocode 9, part 1-2), section 3.3 ----------------------


def en1999_conductivity_w_mk(temperature_c: ArrayLike, *, alloy_series: int) -> NDArray:
    """λ of aluminium alloys, EN 1999-1-2:2007 §3.3.4 (0-500 degC), W/(m·K).

    Series 1000/3000/6000: λ = 0.07·θ + 190; series 2000/4000/5000/7000: λ = 0.1·θ + 140.
    """
    t = np.asarray(temperature_c, dtype=float)
    if alloy_series in (1000, 3000, 6000):
        return 0.07 * t + 190.0
    if alloy_series in (2000, 4000, 5000, 7000):
        return 0.1 * t + 140.0
    msg = f"no EN 1999-1-2 conductivity for alloy series {alloy_series}"
    raise MaterialError(msg)


def en1999_specific_heat_j_kgk(temperature_c: ArrayLike) -> NDArray:
    """c_p of aluminium alloys, EN 1999-1-2:2007 §3.3.3: c = 0.41·θ + 903 J/(kg·K)."""
    return 0.41 * np.asarray(temperature_c, dtype=float) + 903.0


def en1999_thermal_strain(temperature_c: ArrayLike) -> NDArray:
    """Thermal elongation Δl/l of aluminium alloys, EN 1999-1-2:2007 §3.3.1.1 (0-500 degC)."""
    t = np.asarray(temperature_c, dtype=float)
    return 0.1e-7 * t * t + 22.5e-6 * t - 4.5e-4


def aluminium(name: str, *, alloy_series: int, density_20c_kg_m3: float) -> Material:
    """An aluminium alloy from EN 1999-1-2 (λ, c_p) and ρ(T) = ρ_20 scaled by the thermal strain.

    ρ(T) = ρ_20 · ((1 + ε(20)) / (1 + ε(T)))³ with ε from :func:`en1999_thermal_strain`;
    ρ_20 from the paper's Table A2. The formulas are held constant above 600 degC.
    """
    t = np.asarray([x for x in _GRID_C if x <= 600.0])
    strain = en1999_thermal_strain(t)
    rho = density_20c_kg_m3 * ((1.0 + en1999_thermal_strain(20.0)) / (1.0 + strain)) ** 3
    return Material(
        name=name,
        temperature_c=tuple(t.tolist()),
        conductivity_w_mk=tuple(en1999_conductivity_w_mk(t, alloy_series=alloy_series).tolist()),
        density_kg_m3=tuple(rho.tolist()),
        specific_heat_j_kgk=tuple(en1999_specific_heat_j_kgk(t).tolist()),
        source=(
            "EN 1999-1-2:2007 (Eurocode 9) section 3.3: lambda, c_p, thermal strain; "
            "rho_20 from Meyer et al. 2021 Table A2"
        ),
    )


EN_AW_6082_T6 = aluminium("EN AW-6082-T6", alloy_series=6000, density_20c_kg_m3=2700.0)
EN_AW_2024_T3 = aluminium("EN AW-2024-T3", alloy_series=2000, density_20c_kg_m3=2770.0)

# --- steel backing plate: constants, eq. (26)-(28) ------------------------------------------

STEEL_DENSITY_KG_M3 = 7850.0  # eq. (26)
STEEL_SPECIFIC_HEAT_J_KGK = 486.0  # eq. (27)
STEEL_CONDUCTIVITY_W_MK = 49.8  # eq. (28)

STEEL = Material(
    name="steel backing plate",
    temperature_c=(0.0, 800.0),
    conductivity_w_mk=(STEEL_CONDUCTIVITY_W_MK,) * 2,
    density_kg_m3=(STEEL_DENSITY_KG_M3,) * 2,
    specific_heat_j_kgk=(STEEL_SPECIFIC_HEAT_J_KGK,) * 2,
    source="Meyer et al. 2021 eq. (26)-(28), constant",
)

# --- plastics -------------------------------------------------------------------------------
# Tables: (T degC, lambda W/(m K), rho kg/m3, sensible c_p J/(kg K)).

# PE-HD. rho(23) = 960 and lambda(23) = 0.38 from the paper's Table A3; solid-state expansion
# from its linear coefficient 1.8e-4 1/K (volumetric 5.4e-4 1/K) up to the melt; melt density
# 0.78 g/cm3 at 140 degC falling 5e-4 g/cm3/K (typical HDPE melt PVT at 1 bar, e.g. Zoller &
# Walsh, "Standard pressure-volume-temperature data for polymers", 1995). lambda falls with T
# and drops across melting (trend of dos Santos et al., Polymer Testing 32 (2013) 987-994) to
# about 0.25 in the melt. Sensible c_p 1.9 -> 2.7 kJ/(kg K) spans the NETZSCH polymer database
# range for PE-HD (1.8-2.7 J/(g K)); melting peak 133 degC, 201 J/g (NETZSCH DSC, PE-HD).
_PEHD_TABLE = (
    (0.0, 0.39, 965.0, 1800.0),
    (23.0, 0.38, 960.0, 1900.0),
    (60.0, 0.36, 941.0, 2050.0),
    (100.0, 0.33, 921.0, 2250.0),
    (125.0, 0.30, 909.0, 2400.0),
    (140.0, 0.25, 780.0, 2500.0),
    (200.0, 0.25, 750.0, 2600.0),
    (300.0, 0.24, 700.0, 2700.0),
    (800.0, 0.24, 700.0, 2700.0),
)
PE_HD_MELTING = Melting(
    temperature_c=133.0,
    latent_heat_j_kg=201e3,
    width_k=4.0,
    source="NETZSCH polymer database, PE-HD DSC 2nd heating: peak 133 degC, 201 J/g",
)

# PA6-GF30. rho(23) = 1360 and lambda(23) = 0.41 from the paper's Table A3; expansion from its
# linear coefficient 0.6e-4 1/K (volumetric 1.8e-4 1/K), melt about 8 % lighter. Sensible c_p
# by the rule of mixtures of PA6 (1.59-1.70 J/(g K) at room temperature, NETZSCH polymer
# database, rising to about 2.6 in the melt) and E-glass (0.80 rising to 1.1 J/(g K)), 70/30
# by mass. Melting: PA6 peak 223 degC (NETZSCH DSC); enthalpy 70 J/g of the matrix (about 37 %
# crystallinity of the 190 J/g database value) times the matrix mass fraction 0.7 = 49 J/g.
_PA6GF30_TABLE = (
    (0.0, 0.41, 1362.0, 1330.0),
    (23.0, 0.41, 1360.0, 1350.0),
    (100.0, 0.40, 1341.0, 1550.0),
    (200.0, 0.38, 1317.0, 1800.0),
    (230.0, 0.34, 1250.0, 1950.0),
    (300.0, 0.33, 1230.0, 2050.0),
    (800.0, 0.33, 1230.0, 2050.0),
)
PA6_GF30_MELTING = Melting(
    temperature_c=223.0,
    latent_heat_j_kg=49e3,
    width_k=5.0,
    source="NETZSCH polymer database (PA6 peak 223 degC); 70 J/g matrix x 0.7 (estimate)",
)

# PPS-CF. rho(23) = 1550 from the paper's Table A3 (lambda not given there). Through-thickness
# lambda 0.45 W/(m K) is an estimate for a CF/PPS laminate (matrix 0.23-0.31 W/(m K) after the
# NETZSCH "Thermal properties of polymers" table, fibres raise it across the plies); sensible
# c_p by the rule of mixtures of PPS (about 1.1 J/(g K) at room temperature, rising in the
# melt) and carbon fibre (0.7 rising to 1.1 J/(g K)), 43/57 by mass. Melting: PPS 285-290 degC
# (same NETZSCH table), 40 J/g of the matrix x 0.43 = 17 J/g (estimate).
_PPSCF_TABLE = (
    (0.0, 0.45, 1552.0, 850.0),
    (23.0, 0.45, 1550.0, 880.0),
    (100.0, 0.46, 1540.0, 1000.0),
    (200.0, 0.47, 1527.0, 1150.0),
    (280.0, 0.46, 1515.0, 1280.0),
    (300.0, 0.44, 1490.0, 1320.0),
    (400.0, 0.44, 1475.0, 1400.0),
    (800.0, 0.44, 1475.0, 1400.0),
)
PPS_CF_MELTING = Melting(
    temperature_c=285.0,
    latent_heat_j_kg=17e3,
    width_k=4.0,
    source="NETZSCH thermal properties of polymers (PPS 285-290 degC); 40 J/g x 0.43 (estimate)",
)


def plastic(
    name: str,
    table: tuple[tuple[float, float, float, float], ...],
    *,
    melting: Melting,
    tool_temperature_range_c: tuple[float, float],
    source: str,
) -> Material:
    """A plastic from rows ``(T degC, λ W/(m·K), ρ kg/m³, c_p J/(kg·K))``."""
    cols = list(zip(*table, strict=True))
    return Material(
        name=name,
        temperature_c=tuple(cols[0]),
        conductivity_w_mk=tuple(cols[1]),
        density_kg_m3=tuple(cols[2]),
        specific_heat_j_kgk=tuple(cols[3]),
        source=source,
        melting=melting,
        tool_temperature_range_c=tool_temperature_range_c,
    )


# Allowed T_F ranges: from clearly above T_m to below thermal degradation, containing the
# paper's experiments (PE-HD 220-260, PA6-GF30 260-290, PPS-CF 300-340 degC); a choice.
PE_HD = plastic(
    "PE-HD",
    _PEHD_TABLE,
    melting=PE_HD_MELTING,
    tool_temperature_range_c=(150.0, 320.0),
    source="Meyer et al. 2021 Table A3; NETZSCH polymer database; dos Santos et al. 2013",
)
PA6_GF30 = plastic(
    "PA6-GF30",
    _PA6GF30_TABLE,
    melting=PA6_GF30_MELTING,
    tool_temperature_range_c=(235.0, 340.0),
    source="Meyer et al. 2021 Table A3; NETZSCH polymer database; rule of mixtures",
)
PPS_CF = plastic(
    "PPS-CF",
    _PPSCF_TABLE,
    melting=PPS_CF_MELTING,
    tool_temperature_range_c=(295.0, 380.0),
    source="Meyer et al. 2021 Table A3; NETZSCH polymer tables; rule of mixtures (estimate)",
)


@dataclass(frozen=True)
class Layer:
    """One flat layer of the stack.

    Attributes:
        material: its material.
        thickness_mm: thickness, mm.
        cells: number of finite volumes across it (uniform).
    """

    material: Material
    thickness_mm: float
    cells: int = DEFAULT_CELLS_PER_LAYER

    def __post_init__(self) -> None:
        """Validate."""
        if not (math.isfinite(self.thickness_mm) and 0.0 < self.thickness_mm <= 200.0):
            msg = f"layer thickness must be in (0, 200] mm, got {self.thickness_mm}"
            raise MaterialError(msg)
        if not (isinstance(self.cells, int) and 1 <= self.cells <= 5000):
            msg = f"cells per layer must be an int in [1, 5000], got {self.cells}"
            raise MaterialError(msg)


@dataclass(frozen=True)
class LayerStack:
    """Layers from the heated surface (index 0) down to the adiabatic bottom.

    Attributes:
        layers: the layers, top first.
        contact_resistance_m2k_w: thermal contact resistance of each internal interface,
            m²·K/W (empty = ideal contact everywhere, the paper's assumption).
        joint_interface: index of the interface (between layers i and i+1) whose lower side is
            the joining temperature T_J (0: aluminium / plastic).
        latent_heat: include the apparent c_p peak of melting.
        initial_temperature_c: uniform start temperature, degC.
        bottom_temperature_c: None = adiabatic bottom (section 7.1); a value holds the
            bottom face at that temperature (used to check steady states).
        name: preset name or "custom".
    """

    layers: tuple[Layer, ...]
    contact_resistance_m2k_w: tuple[float, ...] = ()
    joint_interface: int = 0
    latent_heat: bool = True
    initial_temperature_c: float = INITIAL_TEMPERATURE_C
    bottom_temperature_c: float | None = None
    name: str = field(default="custom")

    def __post_init__(self) -> None:
        """Validate."""
        if len(self.layers) < 2:
            msg = f"a stack needs >= 2 layers, got {len(self.layers)}"
            raise MaterialError(msg)
        n_if = len(self.layers) - 1
        if self.contact_resistance_m2k_w and len(self.contact_resistance_m2k_w) != n_if:
            msg = f"need {n_if} contact resistances (or none), got {self.contact_resistance_m2k_w}"
            raise MaterialError(msg)
        if any(not (math.isfinite(r) and r >= 0.0) for r in self.contact_resistance_m2k_w):
            msg = (
                f"contact resistances must be finite and >= 0, got {self.contact_resistance_m2k_w}"
            )
            raise MaterialError(msg)
        if not 0 <= self.joint_interface < n_if:
            msg = f"joint_interface must be in [0, {n_if - 1}], got {self.joint_interface}"
            raise MaterialError(msg)
        if not math.isfinite(self.initial_temperature_c):
            msg = "initial temperature must be finite"
            raise MaterialError(msg)
        if self.bottom_temperature_c is not None and not math.isfinite(self.bottom_temperature_c):
            msg = "bottom temperature must be finite or None (adiabatic)"
            raise MaterialError(msg)

    @property
    def plastic(self) -> Material:
        """The material below the joint interface (the plastic)."""
        return self.layers[self.joint_interface + 1].material

    @property
    def joint_depth_mm(self) -> float:
        """Depth of the joint interface below the heated surface, mm."""
        return float(sum(layer.thickness_mm for layer in self.layers[: self.joint_interface + 1]))


#: (aluminium, thickness mm, plastic, thickness mm) of the machine's presets (docs/design.md)
PRESETS: dict[str, tuple[Material, float, Material, float]] = {
    "pehd_6082": (EN_AW_6082_T6, 3.0, PE_HD, 5.0),
    "pa6gf30_6082": (EN_AW_6082_T6, 3.0, PA6_GF30, 5.0),
    "ppscf_2024": (EN_AW_2024_T3, 2.0, PPS_CF, 2.17),
}


def preset_stack(
    name: str,
    *,
    cells_per_layer: int = DEFAULT_CELLS_PER_LAYER,
    backing_thickness_mm: float = BACKING_PLATE_THICKNESS_MM,
    latent_heat: bool = True,
    contact_resistance_m2k_w: float = 0.0,
) -> LayerStack:
    """The three-layer stack (aluminium, plastic, steel backing plate) of a machine preset.

    Args:
        name: ``pehd_6082``, ``pa6gf30_6082`` or ``ppscf_2024``.
        cells_per_layer: cells in each layer.
        backing_thickness_mm: thickness of the steel backing plate, mm.
        latent_heat: include the melting peak of the plastic.
        contact_resistance_m2k_w: contact resistance of both interfaces, m²·K/W (0 = ideal).

    Raises:
        MaterialError: unknown preset or invalid values.
    """
    if name not in PRESETS:
        msg = f"unknown material preset {name!r}; known: {', '.join(sorted(PRESETS))}"
        raise MaterialError(msg)
    metal, metal_mm, poly, poly_mm = PRESETS[name]
    layers = (
        Layer(metal, metal_mm, cells_per_layer),
        Layer(poly, poly_mm, cells_per_layer),
        Layer(STEEL, backing_thickness_mm, cells_per_layer),
    )
    rc = (contact_resistance_m2k_w,) * 2 if contact_resistance_m2k_w != 0.0 else ()
    return LayerStack(layers, contact_resistance_m2k_w=rc, latent_heat=latent_heat, name=name)

"""The uncertainty model: distributions of the plant's parameters around the calibrated machine.

A model is a YAML file (the default is ``config/uncertainty.yaml`` of fpj_studies, documented
in docs/robustness.md). Each parameter names a field of the plant by its path:

- ``machine.<field>[.<field>...]``: the :class:`~fpj_sim.core.config.MachineConfig` (force
  dynamics, sensors, ambient, ...);
- ``material.<field>[.<field>...]``: the :class:`~fpj_sim.core.materials.MaterialPreset` of the
  weld's material (mechanics, sheets; its eq. (7) parameters act only on the ideal plant);
- ``plant.<field>``: the :class:`~fpj_sim.core.plant.PlantParams` of the weld's material, the
  physical plant the simulated machine runs by default (heat partition, heat capacities and
  losses, friction law, the seam disturbance's amplitude and correlation length).

and how it is drawn: ``normal`` (``mean``, ``std``, optional ``low`` / ``high`` truncation),
``uniform`` (``low``, ``high``), ``lognormal`` (``median``, ``sigma`` of the log),
``triangular`` (``low``, ``peak``, ``high``) or ``fixed`` (``value``: every weld the same, a
what-if plant; the seeds still differ). With ``mode: factor`` the draw multiplies the
calibrated value (``mean: 1, std: 0.05`` is ±5 %), with ``mode: value`` it replaces it.

One more kind is not a field: ``kind: tms_dropouts`` draws TMS drop-outs of the WLAN link as a
Poisson process (``rate_per_min`` of feed time over ``horizon_s``, durations uniform in
``duration_s: [low, high]``) and adds them to the machine's faults.

Every draw is reproducible alone: parameter ``p`` of the weld with seed ``s`` comes from its
own generator ``default_rng([s, crc32(p)])``, so the value depends on the seed and the
parameter's name only (adding a parameter to the model does not change the others' draws), and
on no row, set-point, worker or domain.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from fpj_common.yaml_text import yaml_problem
from fpj_studies.errors import StudyError

DISTRIBUTIONS = ("normal", "uniform", "lognormal", "triangular", "fixed")
MODES = ("factor", "value")
ROOTS = ("machine", "material", "plant")
_NEEDS = {
    "normal": ("mean", "std"),
    "uniform": ("low", "high"),
    "lognormal": ("median", "sigma"),
    "triangular": ("low", "peak", "high"),
    "fixed": ("value",),
}


def default_model_path() -> Path:
    """The installed ``share/fpj_studies/config/uncertainty.yaml`` (or the source tree's)."""
    import os

    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        path = Path(prefix) / "share" / "fpj_studies" / "config" / "uncertainty.yaml"
        if prefix and path.is_file():
            return path
    return Path(__file__).resolve().parents[2] / "config" / "uncertainty.yaml"


@dataclass(frozen=True)
class Parameter:
    """One uncertain parameter.

    Attributes:
        name: short name (the CSV column).
        path: ``machine.…`` or ``material.…`` field path; empty for ``tms_dropouts``.
        kind: ``field`` or ``tms_dropouts``.
        distribution: one of :data:`DISTRIBUTIONS` (fields).
        mode: ``factor`` (times the calibrated value) or ``value``.
        args: the distribution's arguments (``mean``, ``std``, ``low``, ...).
        source: where the spread comes from (datasheet, paper, measurement).
    """

    name: str
    path: str
    kind: str
    distribution: str
    mode: str
    args: Mapping[str, float]
    source: str

    def draw(self, rng: np.random.Generator) -> float:
        """One draw of the distribution (for ``tms_dropouts``: the number of drop-outs)."""
        a = self.args
        if self.kind == "tms_dropouts":
            return float(rng.poisson(a["rate_per_min"] * a["horizon_s"] / 60.0))
        if self.distribution == "fixed":
            return a["value"]
        if self.distribution == "uniform":
            return float(rng.uniform(a["low"], a["high"]))
        if self.distribution == "triangular":
            return float(rng.triangular(a["low"], a["peak"], a["high"]))
        if self.distribution == "lognormal":
            return float(a["median"] * math.exp(rng.normal(0.0, a["sigma"])))
        low, high = a.get("low", -math.inf), a.get("high", math.inf)
        for _ in range(1000):  # truncation by rejection (the bounds lie within a few sigma)
            value = float(rng.normal(a["mean"], a["std"]))
            if low <= value <= high:
                return value
        msg = f"parameter {self.name}: the bounds [{low}, {high}] are too far in the tails"
        raise StudyError(msg)


@dataclass(frozen=True)
class UncertaintyModel:
    """The uncertain parameters of the plant (see the module docstring)."""

    parameters: tuple[Parameter, ...]
    description: str = ""
    digest: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        """The parameter names in model order (CSV columns)."""
        return tuple(p.name for p in self.parameters)

    def sample(self, seed: int) -> dict[str, float]:
        """The draw of every parameter for the weld with ``seed`` (name -> value)."""
        out: dict[str, float] = {}
        for p in self.parameters:
            rng = np.random.default_rng([seed, zlib.crc32(p.name.encode())])
            out[p.name] = p.draw(rng)
        return out

    def apply(
        self, draws: Mapping[str, float], machine: Any, preset: Any, *, seed: int
    ) -> tuple[Any, Any]:
        """The machine config and the material preset with the draws put in.

        Args:
            draws: name -> value, as :meth:`sample` gives.
            machine: the calibrated :class:`~fpj_sim.core.config.MachineConfig`.
            preset: the calibrated :class:`~fpj_sim.core.materials.MaterialPreset`.
            seed: the weld's seed (drop-out times).

        Raises:
            StudyError: a drawn value is not valid for the plant (its config says why).
        """
        from fpj_sim.core.plant_table import plant_params

        plant = machine.plant_params or plant_params(preset.name)
        roots = {"machine": machine, "material": preset, "plant": plant}
        for p in self.parameters:
            if p.kind == "tms_dropouts":
                roots["machine"] = _with_dropouts(roots["machine"], p, draws[p.name], seed)
                continue
            root, *fields = p.path.split(".")
            calibrated = float(_get(roots[root], fields))
            value = calibrated * draws[p.name] if p.mode == "factor" else draws[p.name]
            try:
                roots[root] = _replace(roots[root], fields, value)
            except ValueError as exc:  # the configs' own validation (ConfigError)
                msg = f"parameter {p.name} = {value:g} is not valid for the plant: {exc}"
                raise StudyError(msg) from None
        if roots["plant"] is not plant:  # the physical plant's draws go in with the machine
            roots["machine"] = dataclasses.replace(roots["machine"], plant_params=roots["plant"])
        return roots["machine"], roots["material"]


def _get(obj: Any, fields: list[str]) -> Any:
    for name in fields:
        obj = getattr(obj, name)
    return obj


def _replace(obj: Any, fields: list[str], value: Any) -> Any:
    """``obj`` with the nested field ``fields`` set to ``value`` (frozen dataclasses)."""
    head, *rest = fields
    current = getattr(obj, head)
    new = _replace(current, rest, value) if rest else type(current)(value)
    return dataclasses.replace(obj, **{head: new})


def _with_dropouts(machine: Any, p: Parameter, count: float, seed: int) -> Any:
    """The machine config with the ``count`` drop-outs of the weld with ``seed`` added."""
    from fpj_sim.core.faults import Fault

    rng = np.random.default_rng([seed, zlib.crc32(f"{p.name}/times".encode())])
    horizon = p.args["horizon_s"]
    starts = np.sort(rng.uniform(0.0, horizon, int(count)))
    low, high = p.args["duration_low_s"], p.args["duration_high_s"]
    faults = tuple(
        Fault("temperature", "dropout", float(s), float(rng.uniform(low, high))) for s in starts
    )
    config = dataclasses.replace(machine.faults, faults=machine.faults.faults + faults)
    return dataclasses.replace(machine, faults=config)


def _check_path(name: str, path: str) -> None:
    from fpj_sim.core.config import MachineConfig
    from fpj_sim.core.materials import get_preset
    from fpj_sim.core.plant_table import plant_params

    root, *fields = path.split(".")
    if root not in ROOTS or not fields:
        msg = f"parameter {name}: path {path!r} must start with machine., material. or plant."
        raise StudyError(msg)
    obj: Any = {
        "machine": MachineConfig,
        "material": lambda: get_preset("pehd_6082"),
        "plant": lambda: plant_params("pehd_6082"),
    }[root]()
    for field_name in fields:
        if not dataclasses.is_dataclass(obj) or field_name not in {
            f.name for f in dataclasses.fields(obj)
        }:
            msg = f"parameter {name}: {path!r} names no field of the plant ({field_name!r})"
            raise StudyError(msg)
        obj = getattr(obj, field_name)
    if isinstance(obj, bool) or not isinstance(obj, int | float):
        msg = f"parameter {name}: {path!r} is not a number of the plant"
        raise StudyError(msg)


def _number(name: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        msg = f"parameter {name}: {key} must be a finite number, got {value!r}"
        raise StudyError(msg)
    return float(value)


def _parameter(item: Any) -> Parameter:
    if not isinstance(item, dict) or not isinstance(item.get("name"), str):
        msg = f"every parameter needs a name: {item!r}"
        raise StudyError(msg)
    name = item["name"]
    source = str(item.get("source", "")).strip()
    if not source:
        msg = f"parameter {name}: give the source of its spread (source: ...)"
        raise StudyError(msg)
    kind = str(item.get("kind", "field"))
    if kind == "tms_dropouts":
        args = {
            "rate_per_min": _number(name, "rate_per_min", item.get("rate_per_min")),
            "horizon_s": _number(name, "horizon_s", item.get("horizon_s", 120.0)),
        }
        duration = item.get("duration_s")
        if not (isinstance(duration, list) and len(duration) == 2):
            msg = f"parameter {name}: duration_s must be [low, high] in s"
            raise StudyError(msg)
        args["duration_low_s"] = _number(name, "duration_s", duration[0])
        args["duration_high_s"] = _number(name, "duration_s", duration[1])
        if not (
            args["rate_per_min"] >= 0 and 0 < args["duration_low_s"] <= args["duration_high_s"]
        ):
            msg = f"parameter {name}: need rate >= 0 and 0 < duration low <= high"
            raise StudyError(msg)
        return Parameter(name, "", kind, "poisson", "value", args, source)
    if kind != "field":
        msg = f"parameter {name}: kind {kind!r} unknown (field or tms_dropouts)"
        raise StudyError(msg)
    path = str(item.get("path", ""))
    _check_path(name, path)
    distribution = str(item.get("distribution", ""))
    if distribution not in DISTRIBUTIONS:
        msg = (
            f"parameter {name}: distribution {distribution!r} unknown ({', '.join(DISTRIBUTIONS)})"
        )
        raise StudyError(msg)
    mode = str(item.get("mode", "factor"))
    if mode not in MODES:
        msg = f"parameter {name}: mode {mode!r} unknown (factor or value)"
        raise StudyError(msg)
    keys = _NEEDS[distribution] + (("low", "high") if distribution == "normal" else ())
    args = {k: _number(name, k, item[k]) for k in keys if k in item}
    missing = [k for k in _NEEDS[distribution] if k not in args]
    if missing:
        msg = f"parameter {name}: {distribution} needs {', '.join(missing)}"
        raise StudyError(msg)
    low, high = args.get("low", -math.inf), args.get("high", math.inf)
    ok = {
        "normal": args.get("std", 0.0) > 0 and low < high,
        "uniform": low < high,
        "lognormal": args.get("median", 0.0) > 0 and args.get("sigma", 0.0) > 0,
        "triangular": low <= args.get("peak", math.nan) <= high and low < high,
        "fixed": True,  # any finite value: the plant's own validation judges it per weld
    }[distribution]
    if not ok:
        msg = f"parameter {name}: {distribution} arguments out of order or not positive: {args}"
        raise StudyError(msg)
    return Parameter(name, path, kind, distribution, mode, args, source)


def installed_models() -> dict[str, Path]:
    """The uncertainty models installed beside the default one, by name (file stem)."""
    return {p.stem: p for p in sorted(default_model_path().parent.glob("*.yaml"))}


def resolve_model_path(text: str | None) -> Path:
    """The model file ``--uncertainty`` names (``None``: the default model).

    ``text`` is a YAML file or the name of an installed model (``seeds_only``).

    Raises:
        StudyError: a bare name that is neither a file nor an installed model.
    """
    if text is None:
        return default_model_path()
    path = Path(text)
    if path.exists() or len(path.parts) > 1 or path.suffix:
        return path
    models = installed_models()
    if text not in models:
        msg = f"{text!r} is no file and no installed model (installed: {', '.join(models)})"
        raise StudyError(msg)
    return models[text]


def load_model(path: Path | None = None) -> UncertaintyModel:
    """Read and check an uncertainty model (default: :func:`default_model_path`).

    Raises:
        StudyError: the file is missing or not a valid model (the message says what).
    """
    path = path or default_model_path()
    try:
        text = path.read_text(encoding="utf-8")
        data = yaml.safe_load(text)
    except OSError as exc:
        msg = f"cannot read the uncertainty model {path}: {exc.strerror or exc}"
        raise StudyError(msg) from None
    except yaml.YAMLError as exc:
        msg = f"the uncertainty model {path} is not valid YAML{yaml_problem(exc)}"
        raise StudyError(msg) from None
    if not isinstance(data, dict) or not isinstance(data.get("parameters"), list):
        msg = f"the uncertainty model {path} needs a list 'parameters'"
        raise StudyError(msg)
    parameters = tuple(_parameter(item) for item in data["parameters"])
    names = [p.name for p in parameters]
    if len(set(names)) != len(names):
        msg = f"the uncertainty model {path} repeats a parameter name"
        raise StudyError(msg)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    return UncertaintyModel(parameters, str(data.get("description", "")), digest)

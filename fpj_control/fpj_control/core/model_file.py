"""The YAML model files of fpj_control: one layout for every process model (pure, no ROS).

A model file is a mapping::

    format: fpj_temperature_model     # names the model; a reader rejects any other
    version: 1                        # 1 <= version <= the reader's version
    material: pehd_6082
    source: where the numbers come from
    parameters: {name: number, ...}   # exactly the model's parameter names
    fit: {metric: number, ...}        # written by the identification, may be empty

:func:`read_model_file` checks the layout and returns the keyword arguments of the model's
parameter class (which validates the values); :func:`write_model_file` writes the same layout
under a comment header.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from fpj_common.yaml_text import yaml_problem
from fpj_control.errors import ModelFileError

#: the package's ``config`` folder in the source tree
CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"


@dataclass(frozen=True)
class ModelFileFormat:
    """The layout of one kind of model file.

    Attributes:
        name: the ``format`` key (e.g. ``fpj_force_model``).
        kind: what the file holds, in messages (e.g. ``force model``).
        version: the version written, and the highest read.
        keys: the parameter names, in the order written.
        required: how many of the first ``keys`` a file must have (the rest keep their
            defaults); ``None`` = all.
        header: comment lines written above the YAML (each starting with ``#``).
        since: the version that introduced a parameter, for those added after version 1
            (a file of an older version that has one is rejected: it was not written by
            the reader of its version).
    """

    name: str
    kind: str
    version: int
    keys: tuple[str, ...]
    required: int | None = None
    header: str = ""
    since: Mapping[str, int] = field(default_factory=dict)


def config_path(filename: str) -> Path:
    """``filename`` in the package's ``config`` folder of the source tree."""
    return CONFIG_DIR / filename


def read_model_file(path: str | Path, fmt: ModelFileFormat) -> dict[str, Any]:
    """Read a model file of layout ``fmt``.

    Returns:
        The keyword arguments of the parameter class: the parameters, ``material``,
        ``source`` and ``fit``.

    Raises:
        ModelFileError: the file is missing, not YAML, of another format or version,
            lacks parameters or has unknown ones.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        msg = f"cannot read {fmt.kind} {path}: {exc}"
        raise ModelFileError(msg) from None
    except yaml.YAMLError as exc:
        msg = f"{fmt.kind} {path} is not valid YAML{yaml_problem(exc)}"
        raise ModelFileError(msg) from None
    if not isinstance(doc, dict) or doc.get("format") != fmt.name:
        msg = f"{path} is not a {fmt.name} file (format key missing or different)"
        raise ModelFileError(msg)
    version = doc.get("version")
    if not isinstance(version, int) or not 1 <= version <= fmt.version:
        msg = f"{path}: unsupported version {version!r} (reader knows <= {fmt.version})"
        raise ModelFileError(msg)
    params = doc.get("parameters")
    if not isinstance(params, dict):
        msg = f"{path}: 'parameters' mapping missing"
        raise ModelFileError(msg)
    missing = [key for key in fmt.keys[: fmt.required] if key not in params]
    unknown = sorted(set(params) - set(fmt.keys))
    problems = [f"parameters missing: {', '.join(missing)}"] if missing else []
    problems += [f"unknown parameters: {', '.join(unknown)}"] if unknown else []
    newer = [key for key in params if fmt.since.get(key, 1) > version]
    problems += (
        [f"parameters of a later version than {version}: {', '.join(newer)}"] if newer else []
    )
    if problems:
        msg = f"{path}: {'; '.join(problems)}"
        raise ModelFileError(msg)
    fit = doc.get("fit") or {}
    if not isinstance(fit, dict):
        msg = f"{path}: 'fit' must be a mapping"
        raise ModelFileError(msg)
    return {
        **params,
        "material": str(doc.get("material", "")),
        "source": str(doc.get("source", "")),
        "fit": fit,
    }


def write_model_file(path: str | Path, fmt: ModelFileFormat, params: Any) -> None:
    """Write the model ``params`` (attributes ``fmt.keys``, material, source, fit)."""
    doc: dict[str, Any] = {
        "format": fmt.name,
        "version": fmt.version,
        "material": params.material,
        "source": params.source,
        "parameters": {key: float(getattr(params, key)) for key in fmt.keys},
        "fit": dict(params.fit),
    }
    Path(path).write_text(fmt.header + yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")

"""The rosbags typestore of the fpj graph: ROS 2 Jazzy types plus ``fpj_interfaces``.

The ``fpj_interfaces`` definitions are parsed from the ``.msg`` / ``.srv`` files: from the
installed share folder (``$AMENT_PREFIX_PATH/share/fpj_interfaces``) when present, else from the
source tree (``fpj_interfaces/`` at the repository root). Type hashes are RIHS01, as computed by
rosidl, so they match what ``ros2 bag info`` and the running graph report.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore

from fpj_common import topics

from .errors import UnknownTypeError

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

PACKAGE = "fpj_interfaces"

#: message type of every topic a weld bag records by default (``topics.WELD_TOPICS``)
WELD_TOPIC_TYPES: dict[str, str] = {
    topics.FORCE_TORQUE: f"{PACKAGE}/msg/ForceTorque",
    topics.TOOL_TEMPERATURE: f"{PACKAGE}/msg/ToolTemperature",
    topics.AXIS_STATE: f"{PACKAGE}/msg/AxisState",
    topics.WELD_STATUS: f"{PACKAGE}/msg/WeldStatus",
    topics.SPINDLE_COMMAND: f"{PACKAGE}/msg/SpindleCommand",
    topics.PLUNGE_COMMAND: f"{PACKAGE}/msg/PlungeCommand",
    topics.TEMPERATURE_MPC_DIAGNOSTICS: f"{PACKAGE}/msg/MpcDiagnostics",
    topics.FORCE_MPC_DIAGNOSTICS: f"{PACKAGE}/msg/MpcDiagnostics",
    topics.TEMPERATURE_SETPOINT: f"{PACKAGE}/msg/Setpoint",
    topics.FORCE_SETPOINT: f"{PACKAGE}/msg/Setpoint",
    topics.THERMAL_ESTIMATE: f"{PACKAGE}/msg/ThermalEstimate",
}


def find_interface_dir(
    *, ament_prefix_path: str | None = None, search_from: Path | None = None
) -> Path:
    """Folder holding ``msg/`` and ``srv/`` of ``fpj_interfaces``.

    Args:
        ament_prefix_path: ``os.pathsep``-separated install prefixes; default
            ``$AMENT_PREFIX_PATH``. The first ``<prefix>/share/fpj_interfaces/msg`` wins.
        search_from: where to start looking upwards for the source tree
            (``<dir>/fpj_interfaces/msg``); default this module's folder.

    Raises:
        UnknownTypeError: neither an installed nor a source ``fpj_interfaces`` was found.
    """
    prefixes = (
        os.environ.get("AMENT_PREFIX_PATH", "")
        if ament_prefix_path is None
        else (ament_prefix_path)
    )
    for prefix in filter(None, prefixes.split(os.pathsep)):
        share = Path(prefix) / "share" / PACKAGE
        if (share / "msg").is_dir():
            return share
    start = (search_from or Path(__file__)).resolve()
    for parent in (start, *start.parents):
        candidate = parent / PACKAGE
        if (candidate / "msg").is_dir():
            return candidate
    msg = f"{PACKAGE} message definitions not found (AMENT_PREFIX_PATH or source tree)"
    raise UnknownTypeError(msg)


def parse_interface_dir(interface_dir: Path) -> dict[str, tuple[object, object]]:
    """Parse every ``msg/*.msg`` and ``srv/*.srv`` of an interface package folder.

    A service ``X.srv`` gives the two message types ``<pkg>/srv/X_Request`` and
    ``<pkg>/srv/X_Response`` (the types rosidl generates for it).

    Returns:
        rosbags typesdict (type name -> parse tree), ready for ``Typestore.register``.

    Raises:
        UnknownTypeError: a definition does not parse.
    """
    typs: dict[str, tuple[object, object]] = {}
    try:
        for path in sorted((interface_dir / "msg").glob("*.msg")):
            typs.update(get_types_from_msg(path.read_text(), f"{PACKAGE}/msg/{path.stem}"))
        for path in sorted((interface_dir / "srv").glob("*.srv")):
            request, _, response = path.read_text().partition("\n---")
            for part, text in (("Request", request), ("Response", response.lstrip("-"))):
                # parsed as a msg so that bare type names resolve in the package's msg/;
                # rosidl names the type ``<pkg>/srv/X_Request``
                name = f"{path.stem}_{part}"
                parsed = get_types_from_msg(text, f"{PACKAGE}/msg/{name}")
                typs[f"{PACKAGE}/srv/{name}"] = parsed[f"{PACKAGE}/msg/{name}"]
    except TypesysError as exc:
        first_line = str(exc).splitlines()[0]
        msg = f"cannot parse {PACKAGE} definitions in {interface_dir}: {first_line}"
        raise UnknownTypeError(msg) from None
    return typs


@lru_cache(maxsize=4)
def _cached_typestore(interface_dir: Path) -> Typestore:
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(parse_interface_dir(interface_dir))  # type: ignore[arg-type]
    return store


def fpj_typestore(*, interface_dir: Path | None = None) -> Typestore:
    """The shared typestore: ROS 2 Jazzy types plus ``fpj_interfaces``.

    The store is cached and shared: do not register further types into it (use
    :func:`new_typestore`).
    """
    return _cached_typestore((interface_dir or find_interface_dir()).resolve())


def new_typestore() -> Typestore:
    """A fresh ROS 2 Jazzy typestore without ``fpj_interfaces`` (for a bag's own definitions)."""
    return get_typestore(Stores.ROS2_JAZZY)


def type_hash(msgtype: str, *, store: Typestore | None = None) -> str:
    """RIHS01 type hash of ``msgtype`` (``"RIHS01_<64 hex>"``).

    Raises:
        UnknownTypeError: the type is not in the store.
    """
    store = store or fpj_typestore()
    if msgtype not in store.fielddefs:
        msg = f"unknown message type {msgtype!r}"
        raise UnknownTypeError(msg)
    return store.hash_rihs01(msgtype)


def message_definition(msgtype: str, *, store: Typestore | None = None) -> str:
    """Concatenated ``ros2msg`` definition of ``msgtype`` with all its dependencies.

    Raises:
        UnknownTypeError: the type is not in the store.
    """
    store = store or fpj_typestore()
    if msgtype not in store.fielddefs:
        msg = f"unknown message type {msgtype!r}"
        raise UnknownTypeError(msg)
    return store.generate_msgdef(msgtype, ros_version=2)[0]

"""Every fpj_interfaces type imports, round-trips through real DDS, and matches rosbags' CDR."""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path
from typing import Any

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.ros

MSG_DIR = REPO_ROOT / "fpj_interfaces" / "msg"
SRV_DIR = REPO_ROOT / "fpj_interfaces" / "srv"
MSG_NAMES = sorted(p.stem for p in MSG_DIR.glob("*.msg"))
SRV_NAMES = sorted(p.stem for p in SRV_DIR.glob("*.srv"))


def test_every_definition_is_built() -> None:
    """The CMake list names every .msg/.srv file (a forgotten file would not be generated)."""
    cmake = (REPO_ROOT / "fpj_interfaces" / "CMakeLists.txt").read_text()
    assert len(MSG_NAMES) >= 10 and len(SRV_NAMES) >= 2
    for name in MSG_NAMES:
        assert f'"msg/{name}.msg"' in cmake
    for name in SRV_NAMES:
        assert f'"srv/{name}.srv"' in cmake


def _value_for(type_name: str, seed: int) -> Any:
    """A non-default value of a rosidl field type (deterministic from ``seed``)."""
    if type_name.startswith("sequence<"):
        inner = type_name[len("sequence<") : -1]
        return [_value_for(inner, seed + k) for k in range(3)]
    if type_name in ("double", "float"):
        return 0.5 + seed * 1.25
    if type_name in ("boolean",):
        return seed % 2 == 1
    if type_name in ("octet", "uint8", "int8", "uint16", "int16", "uint32", "int32"):
        return 1 + seed % 100
    if type_name in ("uint64", "int64"):
        return 10_000_000_000 + seed
    if type_name == "string":
        return f"value-{seed}"
    if "/" in type_name:
        package, name = type_name.split("/")
        cls = getattr(importlib.import_module(f"{package}.msg"), name)
        return _filled(cls(), seed)
    raise AssertionError(f"no test value for field type {type_name}")


def _filled(msg: Any, seed: int = 1) -> Any:
    """``msg`` with every field set to a non-default value."""
    for k, (field, type_name) in enumerate(msg.get_fields_and_field_types().items()):
        if field == "nanosec":
            setattr(msg, field, 123_456_789)
        else:
            setattr(msg, field, _value_for(type_name, seed + k))
    return msg


def _as_plain(msg: Any) -> Any:
    """A nested dict/list view of an rclpy or rosbags message for equality checks."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: _as_plain(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if dataclasses.is_dataclass(msg):
        # ROS field names are lower case; rosbags adds the upper-case constants as fields
        fields = [
            f.name
            for f in dataclasses.fields(msg)
            if f.name.islower() and not f.name.startswith("_")
        ]
        return {name: _as_plain(getattr(msg, name)) for name in fields}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ in ("array", "ndarray"):
        return [_as_plain(x) for x in msg]
    if hasattr(msg, "item"):
        return msg.item()
    return msg


@pytest.mark.parametrize("name", MSG_NAMES)
def test_message_round_trip_through_dds(name: str, executor: Any, spin: Any) -> None:
    """A filled message published on a real topic arrives with equal values."""
    from rclpy.node import Node

    cls = getattr(importlib.import_module("fpj_interfaces.msg"), name)
    sent = _filled(cls())
    node = Node(f"roundtrip_{name.lower()}", context=executor.context)
    executor.add_node(node)
    received: list[Any] = []
    node.create_subscription(cls, f"/test/{name}", received.append, 10)
    pub = node.create_publisher(cls, f"/test/{name}", 10)
    assert spin(executor, lambda: pub.get_subscription_count() > 0, 5.0)
    pub.publish(sent)
    assert spin(executor, lambda: bool(received), 5.0), f"{name} never arrived"
    assert _as_plain(received[0]) == _as_plain(sent)


def _padding_only_differences(ours: bytes, theirs: bytes) -> list[int]:
    """Offsets where the two CDR streams differ, asserting each is alignment padding.

    CDR leaves the content of alignment padding unspecified: FastCDR (rclpy) does not clear
    it, rosbags writes zeros. A padding byte precedes a field aligned to 2, 4 or 8 bytes, so a
    difference is acceptable only where rosbags wrote a zero inside a run of zeros that ends at
    an offset (after the 4-byte encapsulation header) aligned to 8 at most 7 bytes later.
    """
    assert len(ours) == len(theirs)
    diffs = [k for k, (a, b) in enumerate(zip(ours, theirs, strict=True)) if a != b]
    for k in diffs:
        assert ours[k] == 0, f"byte {k} differs and is not padding"
        # the next 2-, 4- or 8-aligned payload offset after k must be reached through zeros
        assert any(
            (nxt := k + (-(k - 4)) % align) > k and not any(ours[k:nxt]) for align in (2, 4, 8)
        ), f"byte {k} differs outside padding"
    return diffs


@pytest.mark.parametrize("name", MSG_NAMES)
def test_message_cdr_matches_rosbags(name: str) -> None:
    """rclpy and rosbags encode the same CDR: same values, same bytes up to padding."""
    from rclpy.serialization import deserialize_message, serialize_message
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    for path in MSG_DIR.glob("*.msg"):
        store.register(get_types_from_msg(path.read_text(), f"fpj_interfaces/msg/{path.stem}"))
    cls = getattr(importlib.import_module("fpj_interfaces.msg"), name)
    sent = _filled(cls())
    raw = bytes(serialize_message(sent))
    decoded = store.deserialize_cdr(raw, f"fpj_interfaces/msg/{name}")
    assert _as_plain(decoded) == _as_plain(sent)
    ours = bytes(store.serialize_cdr(decoded, f"fpj_interfaces/msg/{name}"))
    _padding_only_differences(ours, raw)
    assert _as_plain(deserialize_message(ours, cls)) == _as_plain(sent)


@pytest.mark.parametrize("name", SRV_NAMES)
def test_service_round_trip(name: str, executor: Any, spin: Any) -> None:
    """A filled request reaches a real service and its filled response comes back equal."""
    from rclpy.node import Node

    srv = getattr(importlib.import_module("fpj_interfaces.srv"), name)
    request = _filled(srv.Request())
    response = _filled(srv.Response(), seed=7)
    seen: list[Any] = []

    def handle(req: Any, resp: Any) -> Any:
        seen.append(req)
        for field in response.get_fields_and_field_types():
            setattr(resp, field, getattr(response, field))
        return resp

    node = Node(f"service_{name.lower()}", context=executor.context)
    executor.add_node(node)
    node.create_service(srv, f"/test/{name}", handle)
    client = node.create_client(srv, f"/test/{name}")
    assert spin(executor, client.service_is_ready, 5.0)
    future = client.call_async(request)
    assert spin(executor, future.done, 5.0)
    assert _as_plain(seen[0]) == _as_plain(request)
    assert _as_plain(future.result()) == _as_plain(response)


def test_messages_carry_header_stamps() -> None:
    """Every streamed message has a std_msgs/Header (sim-time stamps), the job has none."""
    for path in Path(MSG_DIR).glob("*.msg"):
        text = path.read_text()
        if path.stem == "WeldJob":
            assert "std_msgs/Header" not in text
        else:
            assert "std_msgs/Header header" in text, path.name

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from fpj_common import topics
from fpj_recording.bag.errors import UnknownTypeError
from fpj_recording.bag.typestore import (
    WELD_TOPIC_TYPES,
    find_interface_dir,
    fpj_typestore,
    message_definition,
    type_hash,
)

REPO = Path(__file__).resolve().parents[2]


def test_every_weld_topic_has_an_fpj_type() -> None:
    assert set(WELD_TOPIC_TYPES) == set(topics.WELD_TOPICS)
    store = fpj_typestore()
    for msgtype in WELD_TOPIC_TYPES.values():
        assert msgtype in store.fielddefs


def test_standard_hash_matches_ros_jazzy() -> None:
    # std_msgs/msg/Header as reported by ROS 2 Jazzy (rosidl RIHS01)
    expected = "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01"
    assert type_hash("std_msgs/msg/Header") == expected


def test_service_request_and_response_types_are_parsed() -> None:
    store = fpj_typestore()
    fields = dict(store.fielddefs["fpj_interfaces/srv/StartWeld_Request"][1])
    assert "job" in fields
    assert type_hash("fpj_interfaces/srv/StartWeld_Response").startswith("RIHS01_")


def test_source_tree_found_without_ament_prefix(tmp_path: Path) -> None:
    found = find_interface_dir(ament_prefix_path="", search_from=Path(__file__))
    assert found == REPO / "fpj_interfaces"


def test_installed_share_preferred(tmp_path: Path) -> None:
    share = tmp_path / "share" / "fpj_interfaces" / "msg"
    share.mkdir(parents=True)
    assert find_interface_dir(ament_prefix_path=f"/nonexistent{os.pathsep}{tmp_path}") == (
        share.parent
    )


def test_missing_definitions_raise(tmp_path: Path) -> None:
    with pytest.raises(UnknownTypeError, match="not found"):
        find_interface_dir(ament_prefix_path="", search_from=tmp_path)


def test_unknown_type_raises() -> None:
    with pytest.raises(UnknownTypeError, match="acme"):
        type_hash("acme_msgs/msg/Nothing")
    with pytest.raises(UnknownTypeError, match="acme"):
        message_definition("acme_msgs/msg/Nothing")


def test_hashes_equal_rosidl_generated_ones() -> None:
    """Every message and request/response hash equals the one rosidl wrote at build time."""
    jsons = sorted(
        (REPO / "install" / "fpj_interfaces" / "share" / "fpj_interfaces").glob("*/*.json")
    )
    if not jsons:
        pytest.skip("fpj_interfaces not built (no rosidl type description JSON)")
    checked = 0
    for path in jsons:
        for entry in json.loads(path.read_text())["type_hashes"]:
            name = entry["type_name"]
            if (
                name.endswith("_Event")
                or "service_msgs" in name
                or (name.count("/srv/") and (not name.endswith(("_Request", "_Response"))))
            ):
                continue  # service-level and event types are not recorded
            assert type_hash(name) == entry["hash_string"], name
            checked += 1
    assert checked >= 11

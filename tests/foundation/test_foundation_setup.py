"""The setup script is idempotent: a second run changes nothing, the path rewrite too."""

from __future__ import annotations

import importlib.util
import subprocess
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
SCRIPT = REPO_ROOT / "scripts" / "fix_wheel_cmake_paths.py"

_spec = importlib.util.spec_from_file_location("fix_wheel_cmake_paths", SCRIPT)
assert _spec and _spec.loader
fix = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fix)

BUILDER_LINE = (
    'INTERFACE_INCLUDE_DIRECTORIES "/opt/python/cp311-cp311/include/python3.11;'
    '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"'
)


def test_rewrite_replaces_both_builder_paths_and_is_idempotent(tmp_path: Path) -> None:
    cmake = tmp_path / "share" / "std_msgs" / "cmake" / "export_x__rosidl_generator_pyExport.cmake"
    cmake.parent.mkdir(parents=True)
    cmake.write_text(f"set_target_properties(x PROPERTIES\n  {BUILDER_LINE}\n)\n")
    changed = fix.fix_prefix(tmp_path, "/venv/include/python3.11", "/venv/numpy/include")
    assert changed == [cmake]
    text = cmake.read_text()
    assert '"/venv/include/python3.11;/venv/numpy/include"' in text
    assert "/opt/python" not in text
    assert fix.fix_prefix(tmp_path, "/venv/include/python3.11", "/venv/numpy/include") == []
    assert cmake.read_text() == text


@pytest.mark.ros
def test_installed_wheels_name_no_builder_path() -> None:
    venv = REPO_ROOT / ".venv"
    leftovers = [
        p for p in (venv / "share").glob("*/cmake/*.cmake") if "/opt/python/" in p.read_text()
    ]
    assert leftovers == []


@pytest.mark.ros
def test_second_setup_run_changes_nothing() -> None:
    stamps = [REPO_ROOT / ".venv" / ".fpj-requirements", REPO_ROOT / "install" / ".fpj-build"]
    before = [p.stat().st_mtime_ns for p in stamps]
    cmake_files = sorted((REPO_ROOT / ".venv" / "share").glob("*/cmake/*.cmake"))
    cmake_before = [p.stat().st_mtime_ns for p in cmake_files]
    result = subprocess.run(
        ["bash", str(REPO_ROOT / "scripts" / "setup.sh")],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    assert "installing" not in result.stdout
    assert "building" not in result.stdout
    assert "workspace ready" in result.stdout
    assert [p.stat().st_mtime_ns for p in stamps] == before
    assert [p.stat().st_mtime_ns for p in cmake_files] == cmake_before

"""The install layout is what ``ros2 run`` resolves on a real Jazzy install.

``ros2 run PKG EXE`` asks the ament index for PKG's prefix and runs the executable file
``<prefix>/lib/PKG/EXE``. These tests resolve every executable the packages declare the same
way (ament_index_python, as ros2run does) and check that it is there, executable, and that its
entry point imports.
"""

from __future__ import annotations

import ast
import importlib
import os
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

REPO_ROOT = Path(__file__).resolve().parents[2]
PYTHON_PACKAGES = {
    "fpj_sim": REPO_ROOT / "fpj_sim",
    "fpj_control": REPO_ROOT / "fpj_control",
    "fpj_thermal": REPO_ROOT / "fpj_thermal",
    "fpj_common": REPO_ROOT / "src" / "fpj_common",
    "fpj_recording": REPO_ROOT / "src" / "fpj_recording",
    "fpj_tools": REPO_ROOT / "src" / "fpj_tools",
    "fpj_studies": REPO_ROOT / "src" / "fpj_studies",
}


def declared_executables(package_dir: Path) -> dict[str, str]:
    """``console_scripts`` of a setup.py, name -> ``module:function`` (read with ast)."""
    tree = ast.parse((package_dir / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values, strict=True):
                if isinstance(key, ast.Constant) and key.value == "console_scripts":
                    entries = [ast.literal_eval(e) for e in value.elts]  # type: ignore[attr-defined]
                    return dict(
                        (part.strip() for part in entry.split("=", 1)) for entry in entries
                    )
    return {}


#: the executables the README promises (``ros2 run <pkg> <exe>``)
EXPECTED_EXECUTABLES = {
    "fpj_sim": {"machine"},
    "fpj_control": {"force_mpc", "temperature_mpc"},
    "fpj_thermal": {"tj_estimator"},
    "fpj_recording": {"weld_recorder"},
    "fpj_tools": {"fpj-bag", "fpj-replay", "fpj-sysid"},
    "fpj_studies": {"fpj-weld", "fpj-campaign", "fpj-faults", "fpj-identify-force"},
}


def test_every_promised_executable_is_declared() -> None:
    for package, expected in EXPECTED_EXECUTABLES.items():
        declared = set(declared_executables(PYTHON_PACKAGES[package]))
        assert expected <= declared, (package, expected - declared)


def test_setup_cfg_puts_scripts_where_ros2_run_looks() -> None:
    for package, package_dir in PYTHON_PACKAGES.items():
        cfg = (package_dir / "setup.cfg").read_text()
        assert f"script_dir=$base/lib/{package}" in cfg
        assert f"install_scripts=$base/lib/{package}" in cfg
        assert (package_dir / "resource" / package).is_file()


@pytest.mark.parametrize("package", [*PYTHON_PACKAGES, "fpj_interfaces"])
def test_package_is_in_the_ament_index(package: str) -> None:
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    prefix = Path(get_package_prefix(package))
    marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / package
    assert marker.is_file()
    assert (Path(get_package_share_directory(package)) / "package.xml").is_file()


@pytest.mark.parametrize(
    ("package", "executable", "entry"),
    [
        (package, name, entry)
        for package, package_dir in PYTHON_PACKAGES.items()
        for name, entry in declared_executables(package_dir).items()
    ],
)
def test_executable_resolves_like_ros2_run(package: str, executable: str, entry: str) -> None:
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(package)) / "lib" / package / executable
    assert path.is_file(), f"ros2 run {package} {executable}: {path} missing (rebuild?)"
    assert os.access(path, os.X_OK)
    shebang = path.read_text().splitlines()[0]
    assert shebang.startswith("#!") and Path(shebang[2:].split()[0]).exists()
    module, function = entry.split(":")
    assert callable(getattr(importlib.import_module(module), function))

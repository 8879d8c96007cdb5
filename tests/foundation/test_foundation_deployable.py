"""The deployable packages declare and import nothing of the simulator side (no ROS needed).

A shop installs fpj_common, fpj_control, fpj_thermal, fpj_recording and fpj_tools, not fpj_sim
or fpj_studies (the simulator's studies). Their ``package.xml`` must not name them, and no
module of theirs may import them at import time (``fpj-sysid run`` imports fpj_studies inside
the function that needs it; tests/tools/test_tools_without_simulator.py runs the packages with
the simulator side blocked).
"""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
DEPLOYABLE = {
    "fpj_common": REPO_ROOT / "src" / "fpj_common",
    "fpj_control": REPO_ROOT / "fpj_control",
    "fpj_thermal": REPO_ROOT / "fpj_thermal",
    "fpj_recording": REPO_ROOT / "src" / "fpj_recording",
    "fpj_tools": REPO_ROOT / "src" / "fpj_tools",
}
SIMULATOR_SIDE = ("fpj_sim", "fpj_studies")


def _is_simulator(module: str) -> bool:
    return any(module == s or module.startswith(f"{s}.") for s in SIMULATOR_SIDE)


def module_level_imports(source: str) -> list[str]:
    """Modules imported when the module is imported (not inside a function or class)."""
    found: list[str] = []

    def visit(nodes: list[ast.stmt]) -> None:
        for node in nodes:
            if isinstance(node, ast.Import):
                found.extend(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                found.append(node.module)
            elif isinstance(node, ast.If | ast.Try | ast.With):
                for block in ("body", "orelse", "finalbody", "handlers"):
                    for child in getattr(node, block, []):
                        visit(child.body if isinstance(child, ast.ExceptHandler) else [child])

    visit(ast.parse(source).body)
    return found


@pytest.mark.parametrize("package", DEPLOYABLE)
def test_package_xml_needs_no_simulator(package: str) -> None:
    root = ET.parse(DEPLOYABLE[package] / "package.xml").getroot()
    depends = {e.text for e in root if e.tag.endswith("depend")}
    assert root.findtext("name") == package
    assert not depends & set(SIMULATOR_SIDE), (package, depends & set(SIMULATOR_SIDE))


@pytest.mark.parametrize("package", DEPLOYABLE)
def test_no_module_imports_the_simulator_at_import_time(package: str) -> None:
    sources = sorted((DEPLOYABLE[package] / package).rglob("*.py"))
    assert sources
    offending = {
        str(path.relative_to(REPO_ROOT)): bad
        for path in sources
        if (bad := [m for m in module_level_imports(path.read_text()) if _is_simulator(m)])
    }
    assert not offending


def test_the_import_scan_sees_module_level_imports() -> None:
    source = (
        "import fpj_sim\nfrom fpj_studies.graph import X\n"
        "try:\n    import fpj_sim.core\nexcept ImportError:\n    pass\n"
        "def f():\n    import fpj_studies\n"
    )
    assert module_level_imports(source) == ["fpj_sim", "fpj_studies.graph", "fpj_sim.core"]

"""Rewrite the wheel builder's include paths in the ROS 2 wheels' exported CMake files.

The PyPI wheels of the ROS 2 Jazzy message packages were built in a manylinux container;
their ``*__rosidl_generator_pyExport.cmake`` files name that container's Python and NumPy
include folders (``/opt/python/cp311-cp311/...``). CMake refuses imported targets whose
include folders do not exist, so building any rosidl package against the wheels fails.
This script replaces those paths with the running interpreter's own include folders.

It is idempotent: a second run finds nothing to change and writes nothing.
Usage: ``python fix_wheel_cmake_paths.py PREFIX`` (the venv, whose ``share/`` holds them).
"""

from __future__ import annotations

import argparse
import re
import sys
import sysconfig
from pathlib import Path

import numpy

#: the wheel builder's Python include folder, e.g. /opt/python/cp311-cp311/include/python3.11
PYTHON_INCLUDE_RE = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
#: the wheel builder's NumPy include folder
NUMPY_INCLUDE_RE = re.compile(
    r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/(?:_core|core)/include"
)


def rewrite_text(text: str, python_include: str, numpy_include: str) -> str:
    """Return ``text`` with the builder's include folders replaced by the given ones."""
    text = NUMPY_INCLUDE_RE.sub(numpy_include, text)
    return PYTHON_INCLUDE_RE.sub(python_include, text)


def fix_prefix(prefix: Path, python_include: str, numpy_include: str) -> list[Path]:
    """Rewrite every CMake file below ``prefix/share`` that names the builder's paths.

    Returns:
        The files that were changed (empty on a second run).
    """
    changed: list[Path] = []
    for path in sorted((prefix / "share").glob("*/cmake/*.cmake")):
        text = path.read_text(encoding="utf-8")
        if "/opt/python/" not in text:
            continue
        new = rewrite_text(text, python_include, numpy_include)
        if new != text:
            tmp = path.with_suffix(".cmake.tmp")
            tmp.write_text(new, encoding="utf-8")
            tmp.replace(path)
            changed.append(path)
    return changed


def main(argv: list[str] | None = None) -> int:
    """Command line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("prefix", type=Path, help="install prefix of the wheels (the venv)")
    args = parser.parse_args(argv)
    python_include = sysconfig.get_paths()["include"]
    numpy_include = numpy.get_include()
    for required in (python_include, numpy_include):
        if not Path(required, "Python.h" if required == python_include else "numpy").exists():
            print(
                f"fix_wheel_cmake_paths: include folder {required} is incomplete", file=sys.stderr
            )
            return 1
    changed = fix_prefix(args.prefix, python_include, numpy_include)
    print(f"fix_wheel_cmake_paths: {len(changed)} CMake file(s) rewritten in {args.prefix}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Install rules of fpj_recording (ament_python: executables go to lib/fpj_recording)."""

from __future__ import annotations

from setuptools import find_packages, setup

PACKAGE = "fpj_recording"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="fpj developers",
    maintainer_email="fpj@example.org",
    description="fpj recording: the weld recorder node and the weld bag library (no simulator).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "weld_recorder = fpj_recording.weld_recorder_node:main",
        ],
    },
)

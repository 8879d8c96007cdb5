"""Install rules of fpj_thermal (ament_python: executables go to lib/fpj_thermal for ros2 run)."""

from __future__ import annotations

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "fpj_thermal"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="fpj developers",
    maintainer_email="fpj@example.org",
    description="1D FDM multi-layer estimator of the joining temperature T_J, feed-forward.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": ["tj_estimator = fpj_thermal.tj_estimator_node:main"],
    },
)

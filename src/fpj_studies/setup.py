"""Install rules of fpj_studies (ament_python: executables go to lib/fpj_studies for ros2 run)."""

from __future__ import annotations

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "fpj_studies"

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
    description="fpj studies on the simulator: graph, main job, campaign, faults, Monte Carlo.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "fpj-weld = fpj_studies.weld_main:main",
            "fpj-campaign = fpj_studies.campaign:main",
            "fpj-faults = fpj_studies.faults:main",
            "fpj-identify-force = fpj_studies.identify_force:main",
        ],
    },
)

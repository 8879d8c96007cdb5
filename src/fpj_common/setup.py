"""Install rules of fpj_common (ament_python: executables go to lib/fpj_common for ros2 run)."""

from __future__ import annotations

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "fpj_common"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "tests"]),
    package_data={PACKAGE: ["fastdds_profiles.xml", "fastdds_profiles_localhost.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/machines", glob("config/machines/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="fpj developers",
    maintainer_email="fpj@example.org",
    description="Shared plumbing of the fpj nodes: topics, QoS, parameters, entry point.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [],
    },
)

"""Install rules of fpj_tools (ament_python: executables go to lib/fpj_tools for ros2 run)."""

from __future__ import annotations

from setuptools import find_packages, setup

PACKAGE = "fpj_tools"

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
    description="fpj shop tools without the simulator: fpj-bag, fpj-replay, fpj-sysid.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "fpj-bag = fpj_tools.cli:main",
            "fpj-replay = fpj_tools.replay_main:main",
            "fpj-sysid = fpj_tools.sysid_main:main",
        ],
    },
)

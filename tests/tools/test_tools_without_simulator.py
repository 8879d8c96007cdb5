"""A machine without the simulator: the deployable packages never import fpj_sim or fpj_studies.

A shop installs fpj_control, fpj_thermal, fpj_recording (the recorder and the bag library) and
fpj_tools (``fpj-bag``, ``fpj-replay``, ``fpj-sysid``), not fpj_sim nor fpj_studies (the
simulator's studies). Here a subprocess makes both unimportable (a ``sys.meta_path`` finder
that refuses them) and then imports every module of fpj_recording and fpj_tools, starts the
four control/estimation/recording nodes on real DDS, runs ``fpj-bag`` (info, report, export),
``fpj-replay`` and ``fpj-sysid fit`` on identification bags, and checks that ``fpj-sysid run``
says in one line that it needs the simulator. The bags are recorded first, with the simulator,
by ``fpj-sysid run`` (three Table 1 sets: enough to identify the five parameters).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

rclpy = pytest.importorskip("rclpy")
if not hasattr(pytest.importorskip("fpj_interfaces.msg"), "WeldStatus"):
    pytest.skip("fpj_interfaces not built: source scripts/env.sh", allow_module_level=True)

from fpj_tools.sysid_main import main as sysid_main  # noqa: E402

#: installs the blocker, then runs the command given as argv[1] (and checks the blocker held)
RUNNER = r"""
import importlib.abc
import sys


BLOCKED = ("fpj_sim", "fpj_studies")


def blocked(name):
    return any(name == b or name.startswith(b + ".") for b in BLOCKED)


class NoSimulator(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if blocked(name):
            raise ModuleNotFoundError(f"No module named {name!r} (blocked)", name=name)
        return None


sys.meta_path.insert(0, NoSimulator())
for name in BLOCKED:
    try:
        importlib.import_module(name)
    except ModuleNotFoundError:
        pass
    else:
        raise SystemExit(f"the blocker did not hold for {name}")

command, args = sys.argv[1], sys.argv[2:]
if command == "nodes":
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from fpj_recording.weld_recorder_node import WeldRecorder
    from fpj_control.force_mpc_node import ForceMpcNode
    from fpj_control.temperature_mpc_node import TemperatureMpcNode
    from fpj_thermal.tj_estimator_node import TjEstimatorNode

    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    nodes = [
        ForceMpcNode(context=context),
        TemperatureMpcNode(context=context),
        TjEstimatorNode(context=context),
        WeldRecorder(context=context, parameter_overrides=[
            rclpy.parameter.Parameter("output_dir", value=args[0])
        ]),
    ]
    for node in nodes:
        executor.add_node(node)
    for _ in range(20):
        executor.spin_once(timeout_sec=0.05)
    print("started:", " ".join(sorted(node.get_name() for node in nodes)))
    for node in nodes:
        executor.remove_node(node)
        node.destroy_node()
    executor.shutdown()
    context.try_shutdown()
    code = 0
elif command == "import-all":
    import pkgutil

    names = []
    for package in ("fpj_recording", "fpj_tools"):
        root = importlib.import_module(package)
        names.append(package)
        for info in pkgutil.walk_packages(root.__path__, prefix=package + "."):
            importlib.import_module(info.name)
            names.append(info.name)
    print("imported:", " ".join(names))
    code = 0
elif command == "fpj-bag":
    from fpj_tools.cli import main

    code = main(args)
elif command == "fpj-sysid":
    from fpj_tools.sysid_main import main

    code = main(args)
elif command == "fpj-replay":
    from fpj_tools.replay_main import main

    code = main(args)
else:
    raise SystemExit(f"unknown command {command}")
leaked = sorted(m for m in sys.modules if blocked(m))
if leaked:
    raise SystemExit(f"simulator modules imported: {leaked}")
sys.exit(code)
"""


def _without_simulator(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", RUNNER, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


@pytest.fixture(scope="module")
def identification_bags(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Bags of PS1, PS4 and PS7, recorded on the simulator (the only step that needs it)."""
    out = tmp_path_factory.mktemp("sysid")
    assert sysid_main(["run", str(out), "--sets", "PS1", "PS4", "PS7", "--quiet"]) == 0
    bags = sorted(p for p in out.iterdir() if p.is_dir())
    assert len(bags) == 3
    return bags


@pytest.mark.parametrize("module", ["fpj_sim.core.machine", "fpj_studies.graph"])
def test_the_blocker_makes_the_simulator_side_unimportable(module: str) -> None:
    code = f"import sys; exec(sys.argv[1].split('command, args')[0]); import {module}"
    res = subprocess.run(
        [sys.executable, "-c", code, RUNNER], capture_output=True, text=True, check=False
    )
    assert res.returncode != 0 and f"No module named '{module.split('.')[0]}" in res.stderr


def test_every_module_of_recording_and_tools_imports() -> None:
    res = _without_simulator("import-all")
    assert res.returncode == 0, res.stderr
    imported = res.stdout.split("imported:")[1].split()
    for module in (
        "fpj_recording.weld_recorder_node",
        "fpj_recording.bag.writer",
        "fpj_recording.bag.replay",
        "fpj_tools.cli",
        "fpj_tools.replay_main",
        "fpj_tools.sysid_main",
        "fpj_tools.play_main",
    ):
        assert module in imported


def test_control_estimation_and_recording_nodes_start(tmp_path: Path) -> None:
    res = _without_simulator("nodes", str(tmp_path / "bags"))
    assert res.returncode == 0, res.stderr
    assert "started: force_mpc temperature_mpc tj_estimator weld_recorder" in res.stdout


def test_fpj_bag_reads_weld_bags(identification_bags: list[Path], tmp_path: Path) -> None:
    info = _without_simulator("fpj-bag", "info", str(identification_bags[0]))
    assert info.returncode == 0, info.stderr
    assert "PS1" in info.stdout
    report = _without_simulator("fpj-bag", "report", *map(str, identification_bags))
    assert report.returncode == 0, report.stderr
    assert all(name in report.stdout for name in ("PS1", "PS4", "PS7"))
    csv = tmp_path / "ps1.csv"
    export = _without_simulator(
        "fpj-bag", "export", str(identification_bags[0]), "--wide", "-o", str(csv)
    )
    assert export.returncode == 0, export.stderr
    assert csv.read_text().count("\n") > 100


def test_fpj_replay_reruns_the_estimator_on_a_bag(
    identification_bags: list[Path], tmp_path: Path
) -> None:
    out = tmp_path / "replayed"
    res = _without_simulator("fpj-replay", str(identification_bags[0]), "-o", str(out))
    assert res.returncode == 0, res.stdout + res.stderr  # 0: the outputs are the recorded ones
    assert any(out.iterdir())


def test_fpj_sysid_run_says_in_one_line_that_it_needs_the_simulator(tmp_path: Path) -> None:
    res = _without_simulator("fpj-sysid", "run", str(tmp_path / "bags"), "--sets", "PS1")
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fpj-sysid: error: run needs the simulator")
    assert "Traceback" not in res.stderr


def test_fpj_sysid_fit_fits_the_bags(identification_bags: list[Path], tmp_path: Path) -> None:
    model = tmp_path / "model.yaml"
    res = _without_simulator("fpj-sysid", "fit", *map(str, identification_bags), "-o", str(model))
    assert res.returncode == 0, res.stderr
    assert model.exists() and "fpj_temperature_model" in model.read_text()
    assert "summed NRMSE" in res.stdout

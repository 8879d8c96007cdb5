"""A machine without the simulator: the deployable packages never import fpj_sim.

A shop installs fpj_control, fpj_thermal, the recorder and the bag tools, not fpj_sim. Here a
subprocess makes fpj_sim unimportable (a ``sys.meta_path`` finder that refuses it) and then
starts the four control/estimation/recording nodes on real DDS, runs ``fpj-bag`` on weld bags
and ``fpj-sysid fit`` on identification bags. The bags are recorded first, with the simulator,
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


class NoSimulator(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "fpj_sim" or name.startswith("fpj_sim."):
            raise ModuleNotFoundError(f"No module named {name!r} (blocked)", name=name)
        return None


sys.meta_path.insert(0, NoSimulator())
try:
    import fpj_sim  # noqa: F401
except ModuleNotFoundError:
    pass
else:
    raise SystemExit("the blocker did not hold")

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
elif command == "fpj-bag":
    from fpj_tools.cli import main

    code = main(args)
elif command == "fpj-sysid":
    from fpj_tools.sysid_main import main

    code = main(args)
else:
    raise SystemExit(f"unknown command {command}")
leaked = sorted(m for m in sys.modules if m == "fpj_sim" or m.startswith("fpj_sim."))
if leaked:
    raise SystemExit(f"fpj_sim modules imported: {leaked}")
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


def test_the_blocker_makes_the_simulator_unimportable() -> None:
    code = "import sys; exec(sys.argv[1].split('command, args')[0]); import fpj_sim.core.machine"
    res = subprocess.run(
        [sys.executable, "-c", code, RUNNER], capture_output=True, text=True, check=False
    )
    assert res.returncode != 0 and "No module named 'fpj_sim" in res.stderr


def test_control_estimation_and_recording_nodes_start(tmp_path: Path) -> None:
    res = _without_simulator("nodes", str(tmp_path / "bags"))
    assert res.returncode == 0, res.stderr
    assert "started: force_mpc temperature_mpc tj_estimator weld_recorder" in res.stdout


def test_fpj_bag_reads_weld_bags(identification_bags: list[Path]) -> None:
    info = _without_simulator("fpj-bag", "info", str(identification_bags[0]))
    assert info.returncode == 0, info.stderr
    assert "PS1" in info.stdout
    report = _without_simulator("fpj-bag", "report", *map(str, identification_bags))
    assert report.returncode == 0, report.stderr
    assert all(name in report.stdout for name in ("PS1", "PS4", "PS7"))


def test_fpj_sysid_fit_fits_the_bags(identification_bags: list[Path], tmp_path: Path) -> None:
    model = tmp_path / "model.yaml"
    res = _without_simulator("fpj-sysid", "fit", *map(str, identification_bags), "-o", str(model))
    assert res.returncode == 0, res.stderr
    assert model.exists() and "fpj_temperature_model" in model.read_text()
    assert "summed NRMSE" in res.stdout

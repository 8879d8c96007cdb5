"""The node names are defined once (fpj_common.participants) and every side uses them."""

from __future__ import annotations

import pytest

from fpj_common import participants


def test_the_lockstep_participants_are_the_controllers_and_the_estimator() -> None:
    assert participants.LOCKSTEP_PARTICIPANTS == ("force_mpc", "temperature_mpc", "tj_estimator")
    assert len(set(participants.ALL_NODES)) == len(participants.ALL_NODES) == 5


def test_the_simulated_machine_waits_for_the_shared_participants() -> None:
    from fpj_sim.core.settings import DEFAULT_PARTICIPANTS, NodeSettings

    assert DEFAULT_PARTICIPANTS == participants.LOCKSTEP_PARTICIPANTS
    assert NodeSettings.lockstep_participants == participants.LOCKSTEP_PARTICIPANTS


def test_the_replay_plan_knows_the_nodes_by_their_names() -> None:
    from fpj_recording.bag.replay import NODES

    assert set(NODES) == set(participants.LOCKSTEP_PARTICIPANTS)


@pytest.mark.ros
def test_the_nodes_are_named_from_the_contract() -> None:
    pytest.importorskip("rclpy")
    from fpj_control.force_mpc_node import SPEC as FORCE_SPEC
    from fpj_control.temperature_mpc_node import SPEC as TEMPERATURE_SPEC

    assert FORCE_SPEC.node_name == participants.FORCE_MPC
    assert TEMPERATURE_SPEC.node_name == participants.TEMPERATURE_MPC

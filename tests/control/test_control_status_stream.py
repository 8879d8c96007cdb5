"""A node whose weld-status stream stays silent while a weld runs re-subscribes to it.

A restarted controller's transient-local status reader can stay without any sample of the
machine's writer (Fast DDS issue #3822; docs/safety.md): the node then never takes over. The
MPC nodes and the T_J estimator re-create the subscription, live-only, when the axis state
names a running weld whose status has not arrived for ``STATUS_SILENT_RESUBSCRIBE_S``
(``fpj_common.status_stream``). The fault case ``fmpc-crash-restart`` (quick tier) shows it
end to end.
"""

from __future__ import annotations

import time

import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")
msgs = pytest.importorskip("fpj_interfaces.msg")
if not hasattr(msgs, "SpindleCommand"):  # the source folder seen as a namespace package
    pytest.skip("fpj_interfaces not built: source scripts/env.sh", allow_module_level=True)


@pytest.mark.parametrize("kind", ["temperature", "force", "tj"])
def test_running_weld_without_status_recreates_the_subscription(
    ros_context, executor, kind: str
) -> None:
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy

    from fpj_common import qos, topics
    from fpj_common.phases import WeldPhase
    from fpj_common.status_stream import STATUS_SILENT_RESUBSCRIBE_S
    from fpj_control.force_mpc_node import ForceMpcNode
    from fpj_control.temperature_mpc_node import TemperatureMpcNode
    from fpj_thermal.tj_estimator_node import TjEstimatorNode

    cls = {"temperature": TemperatureMpcNode, "force": ForceMpcNode, "tj": TjEstimatorNode}[kind]
    node = cls(context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=True)])
    machine = rclpy.create_node("status_writer", context=ros_context)
    executor.add_node(node)
    executor.add_node(machine)
    pub = machine.create_publisher(msgs.WeldStatus, topics.WELD_STATUS, qos.STATUS)
    stream = node.status_stream
    assert stream.subscription.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL

    for t_s in (10.0, 10.5, 11.0):  # idle: no status is no fault
        assert not stream.check(t_s, "", WeldPhase.IDLE, "")
    assert not stream.check(11.0, "w1", WeldPhase.FEED, "")
    assert not stream.check(11.0 + STATUS_SILENT_RESUBSCRIBE_S - 0.05, "w1", WeldPhase.FEED, "")
    assert stream.check(11.0 + STATUS_SILENT_RESUBSCRIBE_S, "w1", WeldPhase.FEED, "")
    assert stream.resubscriptions == 1
    assert stream.subscription.qos_profile.durability == DurabilityPolicy.VOLATILE

    # the node's new subscription takes the machine's next status
    received = []
    stream._callback = received.append  # observe what the node would get
    assert not stream.check(19.0, "w1", WeldPhase.FEED, "w1")  # w1's status came
    assert not stream.check(20.0, "w9", WeldPhase.FEED, "w1")
    assert stream.check(21.0, "w9", WeldPhase.FEED, "w1")
    deadline = time.monotonic() + 10.0
    while not received and time.monotonic() < deadline:
        pub.publish(msgs.WeldStatus(weld_id="w9", phase=WeldPhase.FEED))
        executor.spin_once(timeout_sec=0.05)
    assert received and received[0].weld_id == "w9"
    assert stream.resubscriptions == 2

    # its status arrived: no more re-subscriptions; the next weld's missing status counts
    for t_s in (22.0, 23.0):
        assert not stream.check(t_s, "w9", WeldPhase.FEED, "w9")
    assert not stream.check(24.0, "w10", WeldPhase.PLUNGE, "w9")
    assert stream.check(24.0 + STATUS_SILENT_RESUBSCRIBE_S, "w10", WeldPhase.PLUNGE, "w9")
    assert stream.resubscriptions == 3


def test_nodes_check_their_status_stream_with_the_axis_state(ros_context, executor) -> None:
    """The MPC node's step hands the check its newest axis state and status."""
    from rclpy.parameter import Parameter

    from fpj_common.phases import WeldPhase
    from fpj_control.force_mpc_node import ForceMpcNode

    node = ForceMpcNode(
        context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=True)]
    )
    calls = []
    node.status_stream.check = lambda *args: calls.append(args) or False
    node.axis = msgs.AxisState(weld_id="w1", phase=WeldPhase.FEED)
    node._step()
    assert calls and calls[-1][1:] == ("w1", WeldPhase.FEED, "")
    node.destroy_node()

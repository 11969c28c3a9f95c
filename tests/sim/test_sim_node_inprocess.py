"""sim_node in-process on the physics backend: a physics step gone wrong, and physics that stays stuck,
seen from the node."""

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.duration import Duration
from rclpy.parameter import Parameter

from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from catheter_sim.handle.sim_node import SimNode
from catheter_sim.physics.engine import STUCK_AFTER


def step(node):
    """One simulation step of 20 ms, whatever the wall clock did since the last."""
    node.last_step = node.get_clock().now() - Duration(seconds=0.02)
    node.on_step()


def test_a_diverging_physics_step_is_recovered_with_a_warn_diagnostic_and_never_a_nan(context):
    node = SimNode(context=context, parameter_overrides=[Parameter('backend', value='mujoco')])
    published = []
    try:
        node.tip_pose.publish = published.append      # what sim_node would put on tip_pose
        step(node)
        good = node.sample.backbone_points.copy()
        node.physics.engine.data.qvel[5] = math.nan   # as a diverging solver leaves it
        step(node)
        status = node._physics_status()
        assert status.level == DiagnosticStatus.WARN and 'recovered' in status.message
        assert dict((v.key, v.value) for v in status.values)['steps_recovered'] == '1'
        assert all(math.isfinite(v) for m in published
                   for v in (m.pose.position.x, m.pose.position.y, m.pose.position.z, m.pose.orientation.w))
        assert np.allclose(node.sample.backbone_points, good, atol=1e-6)
        step(node)                                     # and it goes on: OK again after a good period
        assert node._physics_status().level == DiagnosticStatus.OK
    finally:
        node.destroy_node()


def test_stuck_physics_is_a_fault_that_stops_following_commands_until_clear_fault(context):
    node = SimNode(context=context, parameter_overrides=[Parameter('backend', value='mujoco')])
    published, responses = [], []
    try:
        node.joint_states.publish = published.append
        step(node)
        engine = node.physics.engine
        engine._in_a_row = STUCK_AFTER - 1             # as after half a second of recovered steps
        engine.data.qvel[5] = math.nan
        step(node)
        assert node.state == 'fault'
        status = node._physics_status()
        assert status.level == DiagnosticStatus.ERROR and 'clear_fault' in status.message
        command = JointState(name=list(node.rack_names), position=[0.0001] * len(node.rack_names))
        node.on_rack_command(command)
        for _ in range(3):
            step(node)
        assert np.allclose(node.axes.target, 0.0)      # the command was ignored
        assert len(published) == 5                     # joint_states still published
        responses.append(node.on_clear_fault(Trigger.Request(), Trigger.Response()))
        assert responses[-1].success and node.state == 'enabled'
        node.on_rack_command(command)
        step(node)
        assert np.allclose(node.axes.target, 0.0001)    # following again
        assert node._physics_status().level == DiagnosticStatus.OK
    finally:
        node.destroy_node()

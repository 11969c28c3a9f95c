"""sim_node in-process on the physics backend: a physics step gone wrong, seen from the node."""

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.duration import Duration
from rclpy.parameter import Parameter

from catheter_sim.handle.sim_node import SimNode


def step(node):
    """One simulation step of 20 ms, whatever the wall clock did since the last."""
    node.last_step = node.get_clock().now() - Duration(seconds=0.02)
    node.on_step()


def test_a_diverging_physics_step_is_an_error_diagnostic_and_the_last_good_state_holds(context):
    node = SimNode(context=context, parameter_overrides=[Parameter('backend', value='mujoco')])
    published = []
    try:
        node.tip_pose.publish = published.append      # what sim_node would put on tip_pose
        step(node)
        good = node.sample.backbone_points.copy()
        node.physics.engine.data.qvel[5] = math.nan   # as a diverging solver leaves it
        step(node)
        status = node._physics_status()
        assert status.level == DiagnosticStatus.ERROR and 'undone' in status.message
        assert all(math.isfinite(v) for m in published
                   for v in (m.pose.position.x, m.pose.position.y, m.pose.position.z, m.pose.orientation.w))
        assert np.allclose(node.sample.backbone_points, good, atol=1e-6)
        step(node)                                     # and it goes on: OK again after a good period
        assert node._physics_status().level == DiagnosticStatus.OK
    finally:
        node.destroy_node()

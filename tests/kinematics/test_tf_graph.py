"""kinematics_node's /tf with sim_node, both as processes: the measured chain, stamped as
catheter_state, with and without an insertion stage."""

import math

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from catheter_common.names import (FRAME_BASE, FRAME_INSERTION, FRAME_TIP, INSERTION_JOINT,
                                   segment_tip_frame)
from catheter_kinematics import robot as robot_module
from catheter_kinematics.frames import FrameTree
from catheter_kinematics.model import CatheterModel
from catheter_msgs.msg import BendVelocity, CatheterState
from tests.kinematics.driving import drive

RATE = 50.0  # Hz, both nodes: light on a shared machine
MODEL = CatheterModel(robot_module.default())
STAGE_PARAMETERS = {'insertion_joint': INSERTION_JOINT, 'insertion_limits': [-0.05, 0.30]}
POSITION_TOLERANCE = 1e-6  # m
ANGLE_TOLERANCE = 1e-6     # rad


def _stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _matrix(position, orientation):
    """4x4 of a translation and a unit quaternion (x, y, z, w) message: Transform's or Pose's."""
    x, y, z, w = orientation.x, orientation.y, orientation.z, orientation.w
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    T[:3, 3] = position.x, position.y, position.z
    return T


def _angle_between(R1, R2):
    """The rotation angle (rad) of R1^T R2, precise near zero: |R1 - R2|_F = 2 sqrt(2) sin(angle / 2)."""
    return 2 * math.asin(min(1.0, np.linalg.norm(R1 - R2) / (2 * math.sqrt(2))))


@pytest.mark.parametrize('has_stage', [True, False], ids=['with stage', 'without stage'])
def test_tf_carries_the_measured_chain_of_catheter_state(graph, probe, has_stage):
    stage_parameters = STAGE_PARAMETERS if has_stage else {}
    graph.start('sim_node', params={'rate': RATE, **stage_parameters})
    probe.collect('joint_states', JointState).wait_for(timeout=20.0, what='the first joint_states')
    tf = probe.collect('/tf', TFMessage)
    states = probe.collect('catheter_state', CatheterState)
    graph.start('kinematics_node', params={'rate': RATE, 'command_timeout': 0.2, **stage_parameters})
    tf.wait_for(timeout=20.0, what='the first /tf message')
    bend = probe.publisher('bend_velocity', BendVelocity)
    probe.wait_for_subscribers('bend_velocity', timeout=20.0)

    # bend both segments (and insert, with a stage), then read the chain where it is bent
    drive(probe, bend, lambda: BendVelocity(u_rate=[0.3, -0.2], v_rate=[0.1, 0.4],
                                             insertion_rate=0.005), seconds=1.0)
    bent = states.wait_for(lambda m: m.mode != CatheterState.MODE_WAITING and m.measured
                           and min(s.bend_angle for s in m.measured) > 0.05
                           and (not has_stage or m.insertion_measured > 0.001),
                           timeout=10.0, what='a catheter_state bent (and inserted) by the commands')
    # the /tf of that tick leaves after its catheter_state: wait until it (or a later one) came
    probe.wait_until(lambda: any(_stamp_ns(m.transforms[0].header.stamp) >= _stamp_ns(bent.header.stamp)
                                 for m in tf.messages), 10.0, 'the /tf of the bent tick')

    tips = [segment_tip_frame(k + 1) for k in range(MODEL.n_segments)]
    parents = ([FRAME_BASE, FRAME_INSERTION] if has_stage else [FRAME_BASE]) + tips
    children = ([FRAME_INSERTION] if has_stage else []) + tips + [FRAME_TIP]
    tree = FrameTree(MODEL, has_stage=has_stage)
    by_stamp = {_stamp_ns(m.transforms[0].header.stamp): m for m in tf.messages}
    # Every catheter_state of a tick (not the waiting ones, which know no configuration)
    # came with its /tf, from the first /tf on. Up to the last /tf: a tick's /tf leaves
    # after its catheter_state, and one writer's messages arrive in order.
    first_tf, last_tf = min(by_stamp), max(by_stamp)
    ticks = [m for m in states.messages if m.mode != CatheterState.MODE_WAITING
             and first_tf <= _stamp_ns(m.header.stamp) <= last_tf]
    assert bent in ticks
    compared = 0
    for state in ticks:
        stamp = _stamp_ns(state.header.stamp)
        assert stamp in by_stamp, f'no /tf stamped as the catheter_state of {stamp} ns'
        message = by_stamp[stamp]
        assert [t.header.frame_id for t in message.transforms] == parents
        assert [t.child_frame_id for t in message.transforms] == children
        assert all(_stamp_ns(t.header.stamp) == stamp for t in message.transforms)
        composed = np.eye(4)
        for transform in message.transforms:
            composed = composed @ _matrix(transform.transform.translation, transform.transform.rotation)
        tip = _matrix(state.tip_pose_measured.position, state.tip_pose_measured.orientation)
        assert np.linalg.norm(composed[:3, 3] - tip[:3, 3]) < POSITION_TOLERANCE, (composed, tip)
        assert _angle_between(composed[:3, :3], tip[:3, :3]) < ANGLE_TOLERANCE, (composed, tip)
        # link by link: the model's chain of the state's own configuration and insertion
        q = np.array([[s.u, s.v] for s in state.measured]).ravel()
        for transform, link in zip(message.transforms, tree.links(q, state.insertion_measured)):
            actual = _matrix(transform.transform.translation, transform.transform.rotation)
            np.testing.assert_allclose(actual, link.transform, atol=1e-12)
        if has_stage:
            assert message.transforms[0].transform.translation.z == state.insertion_measured
        compared += 1
    assert compared >= 10, compared  # about 75 at 50 Hz; fewer on a starved machine

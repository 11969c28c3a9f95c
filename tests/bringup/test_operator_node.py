"""scripted_operator's node presses kinematics_node by the arming rule (catheter_common.arming), in process."""

from types import SimpleNamespace

from rclpy.time import Time

from catheter_common.arming import REARM_AFTER
from catheter_msgs.msg import CatheterState, SegmentState
from catheter_bringup.scripted.scripted_operator_node import ScriptedOperatorNode

PERIOD = 0.02   # s, the operator's tick at 50 Hz


def state(mode, seconds):
    message = CatheterState(mode=mode, measured=[SegmentState(), SegmentState()])
    message.header.stamp = Time(nanoseconds=round(seconds * 1e9)).to_msg()
    return message


def test_the_operator_sends_zeros_until_one_is_in_force_and_again_when_kinematics_node_holds(context):
    node = ScriptedOperatorNode(context=context)
    published = []
    try:
        node.commands = SimpleNamespace(publish=published.append)
        t = 100.0

        def tick(mode):
            nonlocal t
            t += PERIOD
            return node._send_zero(state(mode, t), Time(nanoseconds=round(t * 1e9)))

        assert all(tick(CatheterState.MODE_HOLD) for _ in range(3))    # nothing taken yet: zeros
        # following from here: in force once a state is stamped a command timeout after the first zero
        zeros = [tick(CatheterState.MODE_BEND) for _ in range(10)]
        assert zeros[:6] == [True] * 6 and zeros[-2:] == [False, False]
        assert not any(any(m.u_rate) or any(m.v_rate) for m in published)
        node.moving = True                                             # it steers, and kinematics_node holds
        held = [tick(CatheterState.MODE_HOLD) for _ in range(30)]
        first = held.index(True)
        assert PERIOD * first >= REARM_AFTER - 1e-9 and all(held[first:])
        assert node.press.rearms == 1
    finally:
        node.destroy_node()

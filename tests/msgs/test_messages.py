"""catheter_msgs: every type crosses between two processes unchanged."""

import sys
from pathlib import Path

import pytest
from rclpy.serialization import deserialize_message, serialize_message

from catheter_msgs.msg import BendVelocity, CatheterState, SegmentState

RELAY = Path(__file__).with_name('relay_node.py')


def _segment(seed):
    return SegmentState(bend_angle=0.1 * seed, bend_plane=-0.2 * seed, u=0.3, v=-0.4,
                        curvature=5.0 * seed, length=0.03)


def _catheter_state():
    message = CatheterState(mode=CatheterState.MODE_TIP, active_limits=['rack_3.travel'],
                            insertion_commanded=0.01, insertion_measured=0.009)
    message.header.frame_id = 'catheter_base'
    message.commanded = [_segment(1), _segment(2), _segment(3)]  # N segments, not two
    message.measured = [_segment(4), _segment(5), _segment(6)]
    message.tip_pose_measured.position.z = 0.06
    message.tip_pose_measured.orientation.w = 1.0
    return message


def _bend_velocity():
    message = BendVelocity(u_rate=[0.1, -0.2, 0.3], v_rate=[0.0, 0.5, -0.6], insertion_rate=0.002)
    message.header.stamp.sec = 12
    return message


EXAMPLES = {
    'catheter_msgs/msg/BendVelocity': _bend_velocity,
    'catheter_msgs/msg/CatheterState': _catheter_state,
    'catheter_msgs/msg/SegmentState': lambda: _segment(7),
}


@pytest.mark.parametrize('type_name', sorted(EXAMPLES))
def test_message_round_trips_through_serialization(type_name):
    message = EXAMPLES[type_name]()
    assert deserialize_message(serialize_message(message), type(message)) == message


def test_every_type_crosses_between_processes(graph, probe):
    for index, type_name in enumerate(sorted(EXAMPLES)):
        topic = f'relay_{index}'
        graph.start(sys.executable, args=[str(RELAY), topic, type_name], name=f'relay-{index}')
        message = EXAMPLES[type_name]()
        echo = probe.collect(f'{topic}_echo', type(message))
        publisher = probe.publisher(topic, type(message))
        probe.wait_for_subscribers(topic)
        probe.wait_for_publishers(f'{topic}_echo')

        def republish():
            publisher.publish(message)  # until the relay's discovery of us completes
            return echo.messages
        probe.wait_until(republish, 15.0, f'the echo of {type_name}')
        assert echo.messages[0] == message

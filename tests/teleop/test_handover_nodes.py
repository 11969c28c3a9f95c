"""The handover as processes: joystick_node fed through a fake device, keyboard_node through a pty,
and a stand-in navigator publishing on navigation/bend_velocity."""

import math
import os

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import TwistStamped
from rclpy.qos import DurabilityPolicy

from catheter_msgs.msg import BendVelocity, Supervision
from catheter_teleop.fake_pad import AXIS_FULL
from tests.teleop.test_joystick_node import DEADMAN, LX, device_graph  # noqa: F401 (a fixture)
from tests.teleop.test_keyboard_node import start, terminal  # noqa: F401 (a fixture)

HANDOVER = 5  # RB
NAV_U, NAV_V = [0.01, 0.0], [0.0, -0.02]


def navigator(probe, period=0.02):
    """A stand-in navigator_node: its command at 50 Hz while ``state['on']``, stamped at 0 (the
    teleop restamps); ``state['u']`` may be changed to send something else."""
    publisher = probe.publisher('navigation/bend_velocity', BendVelocity)
    state = {'on': True, 'u': list(NAV_U), 'v': list(NAV_V)}

    def publish():
        if state['on']:
            publisher.publish(BendVelocity(u_rate=state['u'], v_rate=state['v'], insertion_rate=0.0))

    probe.node.create_timer(period, publish)
    return state


def relayed(message):
    return list(message.u_rate) == pytest.approx(NAV_U) and list(message.v_rate) == pytest.approx(NAV_V)


def is_zero_bend(message):
    return not any(message.u_rate) and not any(message.v_rate) and message.insertion_rate == 0.0


def is_state(state, source):
    return lambda m: m.state == state and m.source == source


def test_joystick_handover_relays_stops_and_gives_way_to_the_sticks(device_graph, probe):  # noqa: F811
    pad, _, topics = device_graph  # tip mode (PARAMS): the relay must still go out as BendVelocity
    tip, bend, diagnostics = topics['tip'], topics['bend'], topics['diagnostics']
    supervision = probe.collect('supervision', Supervision)
    nav = navigator(probe)
    supervision.wait_for(is_state(Supervision.IDLE, 'joystick'), timeout=5.0, what='IDLE at rest')
    info = probe.node.get_publishers_info_by_topic('supervision')
    assert [i.qos_profile.durability for i in info] == [DurabilityPolicy.TRANSIENT_LOCAL]  # latched state

    pad.button(HANDOVER, True)
    pad.button(DEADMAN, True)
    command = bend.wait_for(relayed, timeout=5.0, what="the navigator's command on bend_velocity")
    assert command.header.stamp.sec > 0  # restamped with the node's clock
    supervision.wait_for(is_state(Supervision.AUTONOMY, 'joystick'), timeout=5.0, what='AUTONOMY')
    probe.spin_for(0.1)
    count = len(tip.messages)
    probe.spin_for(0.3)
    assert len(tip.messages) == count  # nothing on tip_velocity while relaying
    assert all(relayed(m) for m in bend.messages[-5:])

    # A stick takes over at once; at rest again, the navigator again.
    pad.axis(LX, AXIS_FULL)
    tip.wait_for(lambda m: m.twist.linear.x > 0, timeout=5.0, what="the operator's tip command")
    supervision.wait_for(is_state(Supervision.OPERATOR, 'joystick'), timeout=5.0, what='OPERATOR')
    pad.axis(LX, 0)
    bend.wait_for(relayed, timeout=5.0, what='the relay again')
    supervision.wait_for(is_state(Supervision.AUTONOMY, 'joystick'), timeout=5.0, what='AUTONOMY again')

    # A bad navigator command is not relayed: a zero, and the bad-input diagnostic.
    nav['u'] = [math.nan, 0.0]
    bend.wait_for(is_zero_bend, timeout=5.0, what='a zero for a NaN')
    diagnostics.wait_for(lambda m: any(s.name.endswith('input navigation/bend_velocity')
                                       and s.level == DiagnosticStatus.WARN for s in m.status),
                         timeout=5.0, what='the refusal diagnostic')
    nav['u'] = list(NAV_U)
    bend.wait_for(relayed, timeout=5.0)

    # Releasing the handover button: a zero on bend_velocity at once, IDLE.
    pad.button(HANDOVER, False)
    bend.wait_for(is_zero_bend, timeout=5.0, what='a zero on release of the handover button')
    supervision.wait_for(is_state(Supervision.IDLE, 'joystick'), timeout=5.0, what='IDLE')
    count = len(bend.messages)
    probe.spin_for(0.3)
    assert len(bend.messages) == count  # the relay stopped (the operator's tip zeros go on)

    # Releasing the deadman while relaying: one zero on bend_velocity, IDLE, then silence.
    pad.button(HANDOVER, True)
    bend.wait_for(relayed, timeout=5.0)
    pad.button(DEADMAN, False)
    bend.wait_for(is_zero_bend, timeout=5.0, what='a zero on release of the deadman')
    supervision.wait_for(is_state(Supervision.IDLE, 'joystick'), timeout=5.0)
    counts = len(bend.messages), len(tip.messages)
    probe.spin_for(0.3)
    assert (len(bend.messages), len(tip.messages)) == counts

    # A navigator that stops: its last command is relayed for handover_timeout only.
    pad.button(DEADMAN, True)
    bend.wait_for(relayed, timeout=5.0)
    nav['on'] = False
    bend.wait_for(is_zero_bend, timeout=5.0, what='a zero once the navigator is silent')


def test_keyboard_handover_relays_while_n_repeats(graph, probe, terminal):  # noqa: F811
    master, slave = terminal
    tip = probe.collect('tip_velocity', TwistStamped)
    bend = probe.collect('bend_velocity', BendVelocity)
    supervision = probe.collect('supervision', Supervision)
    navigator(probe)
    start(graph, probe, slave)
    held = {'key': None}

    def autorepeat():  # a held key, as the terminal repeats it (repeat_timeout is 0.15 s)
        if held['key'] is not None:
            os.write(master, held['key'])

    probe.node.create_timer(0.05, autorepeat)
    supervision.wait_for(is_state(Supervision.IDLE, 'keyboard'), timeout=10.0, what='IDLE at rest')

    held['key'] = b'n'
    bend.wait_for(relayed, timeout=10.0, what="the navigator's command on bend_velocity")
    supervision.wait_for(is_state(Supervision.AUTONOMY, 'keyboard'), timeout=5.0, what='AUTONOMY')

    os.write(master, b'w')  # a motion key takes over at once
    tip.wait_for(lambda m: m.twist.linear.y > 0, timeout=5.0, what="the operator's tip command")
    supervision.wait_for(is_state(Supervision.OPERATOR, 'keyboard'), timeout=5.0, what='OPERATOR')
    bend.wait_for(relayed, timeout=5.0, what="the relay after 'w' expired, n still repeating")

    held['key'] = None  # let go: a zero at once, IDLE
    bend.wait_for(is_zero_bend, timeout=5.0, what='a zero on release')
    supervision.wait_for(is_state(Supervision.IDLE, 'keyboard'), timeout=5.0, what='IDLE')
    count = len(bend.messages)
    probe.spin_for(0.3)
    assert len(bend.messages) == count

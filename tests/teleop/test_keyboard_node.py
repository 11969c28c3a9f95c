"""keyboard_node as a process, typing into it through a pseudo-terminal."""

import os
import signal
import termios

import pytest
from geometry_msgs.msg import TwistStamped
from std_srvs.srv import Trigger

from catheter_msgs.msg import BendVelocity
from tests.teleop.stand_in import KinematicsStandIn


@pytest.fixture
def terminal():
    master, slave = os.openpty()
    yield master, slave
    os.close(master)
    os.close(slave)


def press_until(probe, master, key, condition, timeout=10.0, what='a reaction'):
    """Press ``key`` every 0.1 s, as a held key autorepeats, until ``condition()`` holds.

    Repeating covers the start-up race of discovery: a single press could be
    answered before the probe's subscription or service is matched.
    """
    def pressed_and_checked():
        os.write(master, key)
        probe.spin_for(0.1)
        return condition()
    return probe.wait_until(pressed_and_checked, timeout, what)


def first(collector, predicate):
    return lambda: next((m for m in collector.messages if predicate(m)), None)


def lflags(fd):
    return termios.tcgetattr(fd)[3]


def start(graph, probe, slave, **params):
    """keyboard_node on the pty, and a catheter_state that follows its commands (see stand_in)."""
    KinematicsStandIn(probe, probe.collect('tip_velocity', TwistStamped),
                      probe.collect('bend_velocity', BendVelocity))
    process = graph.start('keyboard_node', params={'rate': 50.0, **params}, stdin=slave)
    probe.wait_until(lambda: 'keys:' in process.output(), 20.0, 'the key help')
    return process


@pytest.mark.parametrize('stop_signal', [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_keys_move_then_stop_and_the_terminal_is_restored(graph, probe, terminal, stop_signal):
    master, slave = terminal
    assert lflags(slave) & termios.ECHO and lflags(slave) & termios.ICANON
    tip = probe.collect('tip_velocity', TwistStamped)
    bend = probe.collect('bend_velocity', BendVelocity)
    process = start(graph, probe, slave, max_tip_speed=0.004, key_timeout=0.3)
    assert not lflags(slave) & (termios.ECHO | termios.ICANON)  # cbreak while running

    moving = press_until(probe, master, b'w', first(tip, lambda m: m.twist.linear.y > 0), what='tip motion')
    assert moving.header.frame_id == 'catheter_tip'
    assert moving.twist.linear.y == pytest.approx(0.5 * 0.004)  # initial speed scale 0.5
    tip.wait_for(lambda m: m.twist.linear.y == 0.0, timeout=5.0, what='the zero after the key timeout')

    os.write(master, b'\x1b[18~')  # F7: its digits must not act as keys
    command = press_until(probe, master, b'l', first(bend, lambda m: m.u_rate[1] > 0))  # segment 2 +u
    assert list(command.v_rate) == [0.0, 0.0] and command.u_rate[0] == 0.0
    os.write(master, b'x')
    bend.wait_for(lambda m: not any(m.u_rate), timeout=5.0, what='x stops at once')

    graph.send_signal(process, stop_signal)
    assert process.wait(timeout=10.0) is not None
    restored = lflags(slave)
    assert restored & termios.ECHO and restored & termios.ICANON


def test_space_calls_estop(graph, probe, terminal):
    master, slave = terminal
    calls = []

    def on_estop(request, response):
        calls.append('estop')
        response.success = True
        return response

    probe.node.create_service(Trigger, 'estop', on_estop)
    tip = probe.collect('tip_velocity', TwistStamped)
    process = start(graph, probe, slave)
    press_until(probe, master, b'd', first(tip, lambda m: m.twist.linear.x > 0))
    tip.clear()
    press_until(probe, master, b' ', lambda: calls, what='the estop call')
    # stopped: a zero, and nothing moves after it (a motion command already in flight when the
    # collector was cleared may still arrive first)
    stopped = next(i for i, m in enumerate(tip.messages) if m.twist.linear.x == 0.0)
    assert all(m.twist.linear.x == 0.0 for m in tip.messages[stopped:])
    assert 'estop: calling' in process.output()


def test_refuses_to_start_without_a_terminal(graph):
    process = graph.start('keyboard_node', expect_exit=True)  # stdin is /dev/null
    assert process.wait(timeout=30.0) == 2
    assert 'stdin is not one' in process.output()


def test_a_terminal_that_goes_away_stops_the_motion(graph, probe):
    master, slave = os.openpty()
    try:
        tip = probe.collect('tip_velocity', TwistStamped)
        process = start(graph, probe, slave, key_timeout=2.0, repeat_timeout=1.0)  # long: not the timeout
        press_until(probe, master, b'w', first(tip, lambda m: m.twist.linear.y > 0))
        tip.clear()
        os.close(master)  # the terminal window closes: reads fail
        master = None
        tip.wait_for(lambda m: m.twist.linear.y == 0.0, timeout=5.0, what='a zero')
        probe.wait_until(lambda: 'the terminal is gone' in process.output(), 5.0, 'the error logged')
        graph.check_alive()
    finally:
        if master is not None:
            os.close(master)
        os.close(slave)


def test_ctrl_z_stops_and_hands_the_terminal_back_until_resumed(graph, probe, terminal):
    master, slave = terminal
    tip = probe.collect('tip_velocity', TwistStamped)
    process = start(graph, probe, slave, key_timeout=2.0, repeat_timeout=1.0)
    press_until(probe, master, b'w', first(tip, lambda m: m.twist.linear.y > 0))
    tip.clear()
    graph.send_signal(process, signal.SIGTSTP)
    probe.wait_until(lambda: lflags(slave) & termios.ECHO, 5.0, 'the terminal restored while suspended')
    probe.wait_until(first(tip, lambda m: m.twist.linear.y == 0.0), 5.0, 'a zero on suspend')
    graph.send_signal(process, signal.SIGCONT)
    probe.wait_until(lambda: not lflags(slave) & termios.ECHO, 5.0, 'cbreak again after SIGCONT')
    press_until(probe, master, b'w', first(tip, lambda m: m.twist.linear.y > 0), what='keys work again')

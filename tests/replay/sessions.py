"""The golden operator sessions: scripted input as a gamepad teleop publishes it.

Each session is a list of phases (a command held for a while, or nothing)
sampled at INPUT_RATE. Samples are stamped on the 10 ms grid of the
control rate and logged LATENCY later, as a recorder receives them; so at
replay a sample reaches kinematics_node while its clock reads the sample's
own stamp (see catheter_bags.playback), and the command timeout runs from
that stamp whatever the order in which /clock and the sample arrive.

The graph that plays them, and the parameters it runs with, are GRAPH.
"""

from __future__ import annotations

import dataclasses

from geometry_msgs.msg import TwistStamped
from rclpy.serialization import serialize_message

from catheter_msgs.msg import BendVelocity

NS = 1_000_000_000
START = 2 * NS                 # bag time of the first sample (< startup_timeout of kinematics_node)
INPUT_RATE = 50                # Hz, a teleop node's publish rate
LATENCY = 500_000              # ns from stamp to log time
CONTROL_RATE = 100.0           # Hz, kinematics_node and sim_node: one tick per /clock step
CLOCK_RATE = 100.0             # Hz of /clock steps in bag time
# Bag seconds per wall second when recording and replaying: the graph runs in
# sim time, so a slower replay is the same session with more CPU time per tick
# for four Python processes on a shared 2-core machine (fewer races, see bag_replay.py).
PLAYBACK_RATE = 0.5

# The graph of every recording and replay (parameters of each node).
GRAPH = {
    'sim_node': {'rate': CONTROL_RATE, 'use_sim_time': True},
    'kinematics_node': {'rate': CONTROL_RATE, 'command_timeout': 0.2, 'use_sim_time': True},
}
OUTPUT_TOPICS = ('rack_command', 'catheter_state', 'joint_states')


@dataclasses.dataclass(frozen=True)
class Phase:
    """``kind`` 'tip' (values: m/s in ``frame``) or 'bend' (u rates, v rates: rad/s)."""

    kind: str
    values: tuple
    seconds: float
    frame: str = 'catheter_base'


@dataclasses.dataclass(frozen=True)
class Session:
    description: str
    phases: tuple
    tail: float                # s of clock after the last phase, for the graph to settle

    def duration(self):
        return sum(p.seconds for p in self.phases) + self.tail


def _tip(x, y, seconds, frame='catheter_tip'):
    return Phase('tip', (x, y, 0.0), seconds, frame)


def _bend(u_rates, v_rates, seconds):
    return Phase('bend', (tuple(u_rates), tuple(v_rates)), seconds)


SESSIONS = {
    'tip_mode': Session(
        'tip velocity in the tip frame: +x, then +y, then the deadman released (one zero)',
        (_tip(0.0, 0.0, 0.2), _tip(0.01, 0.0, 0.6), _tip(0.0, 0.01, 0.6), _tip(0.0, 0.0, 0.02)),
        tail=0.3),
    'segment_mode': Session(
        'bend_velocity, one stick per segment, then released (one zero)',
        (_bend([0.0, 0.0], [0.0, 0.0], 0.2), _bend([0.3, 0.0], [0.0, -0.3], 0.6),
         _bend([0.0, 0.4], [0.2, 0.0], 0.6), _bend([0.0, 0.0], [0.0, 0.0], 0.02)),
        tail=0.3),
    'deadman_released': Session(
        'tip velocity in the base frame, then the stream stops mid-motion (no zero): '
        'the command timeout must stop the racks',
        (_tip(0.0, 0.0, 0.2, 'catheter_base'), _tip(0.01, 0.005, 0.8, 'catheter_base')),
        tail=0.5),
    'limit_burst': Session(
        'a burst of fast bend commands at every control tick, into the bend and rack limits',
        (_bend([0.0, 0.0], [0.0, 0.0], 0.2), _bend([4.0, 4.0], [1.0, -1.0], 1.0),
         _bend([0.0, 0.0], [0.0, 0.0], 0.02)),
        tail=0.3),
}
BURST_RATE = 100  # Hz of limit_burst's samples (every control tick)


def _message(phase, stamp):
    if phase.kind == 'tip':
        message = TwistStamped()
        message.header.frame_id = phase.frame
        message.twist.linear.x, message.twist.linear.y, message.twist.linear.z = phase.values
        topic = 'tip_velocity'
    else:
        u_rates, v_rates = phase.values
        message = BendVelocity(u_rate=list(u_rates), v_rate=list(v_rates))
        topic = 'bend_velocity'
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp, NS)
    return topic, message


def input_messages(name):
    """The session's samples as ``(topic, log_time_ns, message)``, in time order."""
    session = SESSIONS[name]
    rate = BURST_RATE if name == 'limit_burst' else INPUT_RATE
    period = NS // rate
    samples = []
    t = START
    for phase in session.phases:
        end = t + int(round(phase.seconds * NS))
        for stamp in range(t, end, period):
            topic, message = _message(phase, stamp)
            samples.append((topic, stamp + LATENCY, message))
        t = end
    return samples


def serialized_inputs(name):
    return [(topic, log_time, serialize_message(message))
            for topic, log_time, message in input_messages(name)]


def end_time(name):
    """Bag time (ns) up to which the clock runs: the last phase's end plus the tail."""
    return START + int(round(SESSIONS[name].duration() * NS))

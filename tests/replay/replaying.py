"""Playing a session into kinematics_node + sim_node and recording what they publish.

Shared by the replay tests and record_golden.py, so the golden bags and the
replays come from the very same graph, player and recorder invocations.
"""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
from pathlib import Path

import numpy as np
from std_srvs.srv import Trigger

from catheter_bags.bag_format import (CLOCK_TOPIC, CONTRACT_TYPES, INPUT_TOPICS, BagWriter,
                                      absolute_topic, bag_info, deserialize, read_messages)
from catheter_bags.bag_qos import CONTRACT_QOS, to_bag_qos
from tests.replay import sessions

GOLDEN = Path(__file__).parent / 'golden'
ACTUATORS = ['rack_1', 'rack_2', 'rack_3', 'rack_4']
NS = sessions.NS
PROCESS_START_TIMEOUT = 30.0   # s: a venv process starting on a busy 2-core machine
PLAY_TIMEOUT_MARGIN = 30.0     # s of wall time beyond the session's own length


def run_session(group, probe, input_bag, output_bag, playback_duration=None, tag=''):
    """Start the graph, play ``input_bag``'s inputs into it, record its outputs to ``output_bag``.

    ``group`` is a catheter_harness.processes.ProcessGroup and ``probe`` a
    harness.Probe in its domain (the tests' ``graph`` and ``probe``
    fixtures). Every process starts at once; the player, started paused
    (holding /clock at the start), is resumed when the recorder has matched
    the publishers of the outputs and the probe sees every endpoint of the
    loop, and then waits until the graph's /clock and input subscriptions
    are matched.
    Returns the player's process after it finished. Raises AssertionError
    (with every process's output) when something fails.
    """
    for node, params in sessions.GRAPH.items():
        group.start(node, params=params, name=f'{node}{tag}')
    recorder = group.start('bag_record', args=['-o', str(output_bag), *sessions.OUTPUT_TOPICS,
                                               CLOCK_TOPIC],
                           params={'use_sim_time': True}, name=f'bag_record{tag}')
    info = bag_info(input_bag)
    inputs = [t for t in info.topics if t.lstrip('/') in INPUT_TOPICS]
    # /clock: the time sources of sim, kinematics and recorder, and the recording.
    waits = ['--wait-for', f'{CLOCK_TOPIC}=4']
    for topic in inputs:
        waits += ['--wait-for', f'{topic}=1']
    args = [str(input_bag), '--topics', *inputs, '--clock-rate', str(sessions.CLOCK_RATE),
            '--rate', str(sessions.PLAYBACK_RATE), '--start-paused', '--exit-when-done',
            '--wait-timeout', str(PROCESS_START_TIMEOUT), *waits]
    if playback_duration is not None:
        args += ['--playback-duration', f'{playback_duration:.9f}']
    player = group.start('bag_play', args=args, name=f'bag_play{tag}', expect_exit=True)

    outputs = [absolute_topic(t) for t in sessions.OUTPUT_TOPICS]
    probe.wait_until(lambda: all(matched_publishers(recorder, t) for t in outputs),
                     PROCESS_START_TIMEOUT, f'bag_record to match the publishers of {outputs}')
    foreign = {t: matched_publishers(recorder, t) for t in outputs if matched_publishers(recorder, t) > 1}
    if foreign:
        raise AssertionError(f'more than one publisher of {foreign} in ROS domain {group.domain_id}: '
                             'processes of another graph (left over?) share it\n' + group.report())
    # Every endpoint of the loop kinematics <-> sim (and the recorder's) is
    # announced, so the nodes have met before the clock starts to run.
    for topic, publishers, subscribers in (('joint_states', 1, 2), ('rack_command', 1, 2)):
        probe.wait_for_publishers(topic, publishers, timeout=PROCESS_START_TIMEOUT)
        probe.wait_for_subscribers(topic, subscribers, timeout=PROCESS_START_TIMEOUT)
    probe.call(Trigger, '/bag_play/resume', timeout=PROCESS_START_TIMEOUT)
    seconds = (info.end - info.start) / NS if playback_duration is None else playback_duration
    probe.wait_until(lambda: not player.alive(),
                     PROCESS_START_TIMEOUT + seconds / sessions.PLAYBACK_RATE + PLAY_TIMEOUT_MARGIN,
                     'bag_play to finish')
    if player.returncode != 0:
        raise AssertionError(f'bag_play exited with {player.returncode}\n{group.report()}')
    group.check_alive()
    code = group.stop(recorder)
    if code != 0 or not (Path(output_bag) / 'metadata.yaml').is_file():
        raise AssertionError(f'bag_record exited with {code}, bag incomplete\n{group.report()}')
    return player


def matched_publishers(recorder, topic):
    """The number of publishers bag_record last said it matched on ``topic`` (0: none yet)."""
    found = re.findall(rf' {re.escape(topic)}: (\d+) publisher\(s\) matched', recorder.output())
    return int(found[-1]) if found else 0


def write_input_bag(name, path):
    """The session's scripted input as a bag (what an operator's teleop would have logged)."""
    with BagWriter(path) as writer:
        topics = {}
        for topic, log_time, payload in sessions.serialized_inputs(name):
            if topic not in topics:
                writer.add_topic(topic, CONTRACT_TYPES[topic], [to_bag_qos(CONTRACT_QOS[topic])])
                topics[topic] = True
            writer.write(topic, log_time, payload)


def merge_golden(input_bag, output_bag, golden_path, name):
    """Golden bag = the session's input (its own log times) + the outputs the graph recorded."""
    if golden_path.exists():
        shutil.rmtree(golden_path)
    custom = {'session': name, 'description': sessions.SESSIONS[name].description,
              'graph': json.dumps(sessions.GRAPH, sort_keys=True),
              'clock_rate': str(sessions.CLOCK_RATE), 'playback_rate': str(sessions.PLAYBACK_RATE),
              'recorded_by': 'tests/replay/record_golden.py'}
    with BagWriter(golden_path, compress=True, custom_data=custom) as writer:
        for bag in (input_bag, output_bag):
            info = bag_info(bag)
            for topic, topic_info in info.topics.items():
                writer.add_topic(topic, topic_info.msgtype, topic_info.qos)
        merged = sorted([*read_messages(input_bag), *read_messages(output_bag)],
                        key=lambda m: m.log_time)
        for message in merged:
            writer.write(message.topic, message.log_time, message.payload)


# -- reading a recording --------------------------------------------------------

def stamp_ns(stamp):
    return stamp.sec * NS + stamp.nanosec


def positions(message):
    order = [list(message.name).index(n) for n in ACTUATORS]
    return np.array([message.position[i] for i in order])


class Recording:
    """The messages of one bag, decoded with rosbags, per topic in log-time order."""

    def __init__(self, path):
        self.path = Path(path)
        self.info = bag_info(path)
        self.topics = {}
        for message in read_messages(path):
            self.topics.setdefault(message.topic.lstrip('/'), []).append(
                (message.log_time, deserialize(message)))

    def messages(self, topic):
        return [m for _, m in self.topics.get(topic.lstrip('/'), [])]

    def logged(self, topic):
        return self.topics.get(topic.lstrip('/'), [])

    def by_stamp(self, topic):
        """``{stamp ns: message}`` of a stamped topic (one message per stamp: the last)."""
        return {stamp_ns(m.header.stamp): m for m in self.messages(topic)}

    def clock(self):
        return np.array(sorted(stamp_ns(m.clock) for m in self.messages(CLOCK_TOPIC)), dtype=np.int64)


def input_topics(recording):
    return [absolute_topic(t) for t in recording.topics if t in INPUT_TOPICS]


# -- comparing a replay with the golden recording ---------------------------------

# How many ticks of motion a graph replay may be ahead of or behind the golden
# recording. Every difference between two runs of the same input through the
# two processes is a race of one tick: a command sample in force one tick
# later, a feedback sample one tick older (it moves the following limit), a
# /clock step dropped (one 20 ms step instead of two of 10 ms). Each shifts
# the trajectory by at most the largest motion of one tick; a session has at
# most four command changes (start, phase changes, release) where a shift can
# arise, so four ticks' worth bounds the sum.
# A period the node misses beyond its cap on one step loses one tick of motion
# (lost_periods), in either run; those are added to the slack.
TICK_SLACK = 4


def lost_periods(recording):
    """Control periods of motion the node lost by missing ticks (none in a clean run).

    kinematics_node integrates at most MAX_STEP_PERIODS periods per tick, so
    a longer gap between two ticks (a starved process) loses the rest.
    """
    from catheter_kinematics.loop import MAX_STEP_PERIODS
    period = NS / sessions.CONTROL_RATE
    stamps = sorted(t for t, m in recording.by_stamp('catheter_state').items() if m.commanded)
    return sum(max(0, round((b - a) / period) - MAX_STEP_PERIODS) for a, b in zip(stamps, stamps[1:]))


def _largest_step(series):
    """Largest change between consecutive samples of ``{stamp: vector}``, per tick (10 ms)."""
    stamps = sorted(series)
    steps = [np.max(np.abs(series[b] - series[a])) / max(1, round((b - a) / (NS / sessions.CONTROL_RATE)))
             for a, b in zip(stamps, stamps[1:])]
    return max(steps, default=0.0)


def _state_vectors(recording):
    out = {}
    for stamp, message in recording.by_stamp('catheter_state').items():
        if not message.commanded:
            continue
        pose = message.tip_pose_commanded.position
        out[stamp] = {
            'commanded': np.ravel([[s.u, s.v] for s in message.commanded]),
            'measured': np.ravel([[s.u, s.v] for s in message.measured]),
            'tip': np.array([pose.x, pose.y, pose.z]),
            'mode': message.mode,
            'limits': tuple(message.active_limits),
        }
    return out


# The modes before the first command takes effect ('waiting', 'hold') are not compared:
# how many ticks they last depends on whether the first command or the first joint_states
# reaches kinematics_node first, and DDS orders samples within a topic only. Every session
# starts with zeros, so its first real mode is 'tip' or 'bend'.
STARTUP_MODES = ('waiting', 'hold')


def after_startup(modes):
    """``modes`` without the leading STARTUP_MODES."""
    start = 0
    while start < len(modes) and modes[start] in STARTUP_MODES:
        start += 1
    return modes[start:]


def modes_in_order(states):
    """The sequence of modes with repeats collapsed: ['hold', 'tip', 'hold']."""
    sequence = []
    for stamp in sorted(states):
        mode = states[stamp]['mode']
        if not sequence or sequence[-1] != mode:
            sequence.append(mode)
    return sequence


@dataclasses.dataclass
class Comparison:
    common_ticks: int
    golden_ticks: int
    errors: dict        # quantity -> largest |replay - golden| over common ticks
    tolerances: dict    # quantity -> slack (ticks) x the golden's largest per-tick change
    slack: int
    final_rack_error: float
    golden_modes: list
    replay_modes: list

    def failures(self):
        problems = [f'{q}: {self.errors[q]:.3g} > {self.tolerances[q]:.3g}'
                    for q in self.errors if not self.errors[q] <= self.tolerances[q]]
        if not self.final_rack_error <= self.tolerances['rack_command']:
            problems.append(f'final rack_command differs by {self.final_rack_error:.3g} m')
        if self.golden_modes != self.replay_modes:
            problems.append(f'modes {self.replay_modes} instead of {self.golden_modes}')
        if self.common_ticks < 0.8 * self.golden_ticks:
            problems.append(f'only {self.common_ticks} of {self.golden_ticks} golden ticks replayed')
        return problems


def compare(golden, replay):
    """Compare a replay's rack_command and catheter_state with the golden recording's, tick by tick."""
    golden_racks = {t: positions(m) for t, m in golden.by_stamp('rack_command').items()}
    replay_racks = {t: positions(m) for t, m in replay.by_stamp('rack_command').items()}
    golden_states, replay_states = _state_vectors(golden), _state_vectors(replay)
    slack = TICK_SLACK + lost_periods(golden) + lost_periods(replay)
    common = sorted(set(golden_racks) & set(replay_racks) & set(golden_states) & set(replay_states))
    errors = {'rack_command': max((np.max(np.abs(replay_racks[t] - golden_racks[t])) for t in common),
                                  default=np.inf)}
    tolerances = {'rack_command': slack * _largest_step(golden_racks)}
    for quantity in ('commanded', 'measured', 'tip'):
        golden_series = {t: s[quantity] for t, s in golden_states.items()}
        errors[f'catheter_state.{quantity}'] = max(
            (np.max(np.abs(replay_states[t][quantity] - golden_series[t])) for t in common),
            default=np.inf)
        tolerances[f'catheter_state.{quantity}'] = slack * _largest_step(golden_series)
    final = common[-1] if common else None
    final_error = np.inf if final is None else float(np.max(np.abs(
        replay_racks[final] - golden_racks[final])))
    return Comparison(len(common), len(golden_racks), errors, tolerances, slack, final_error,
                      after_startup(modes_in_order(golden_states)),
                      after_startup(modes_in_order(replay_states)))

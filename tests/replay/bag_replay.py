"""Offline replay of a golden bag through kinematics_node's pure tick (no ROS graph).

The golden bag holds the operator input with its log times, the /clock
steps the player published, and every rack_command, catheter_state and
joint_states the graph produced. The replay feeds the same inputs, at the
same times, to catheter_kinematics.loop.ControlLoop (the code the node runs
at each tick) and compares what it publishes with the recording:

- ticks: at the stamps of the recorded catheter_state messages (the node
  stamps both outputs with the time of its tick). With event stepping a
  command's own step is a tick too; under the player's stepped clock it
  falls on a clock step, where a timer tick would have been, and takes the
  same inputs (a command arriving while the clock still reads the last tick
  steps nothing: no time passed);
- an input sample logged at ``t`` arrived while the node's clock read the
  last /clock step before ``t`` (the start, for a sample logged at the
  start), and is in force from the first tick at or after ``t``
  (catheter_bags.playback);
- feedback: the node used the newest joint_states it had received, which
  is sim_node's sample of a neighbouring tick (usually the one before;
  later, when its tick callback ran late); which one is a race between two
  processes, and the measured configuration the node reported in
  catheter_state says which it was. The rack positions themselves come
  from the recorded joint_states.

Messages are decoded with rosbags, independently of rclpy.
"""

from __future__ import annotations

import bisect
import dataclasses
import json

import numpy as np

from catheter_kinematics import robot as robot_description
from catheter_kinematics.model import CatheterModel
from tests.replay import replaying
from tests.replay.replaying import Recording, positions, stamp_ns

TOLERANCE = 1e-9          # m and rad: what "the same" means for the offline replay
FEEDBACK_MATCH = 1e-12    # rad: a joint_states sample explains the reported measured state
# joint_states samples stamped this close to a tick (ns) may be the one it used: an
# older one, or, when the node ran its tick's callback late, one stamped a step later.
FEEDBACK_WINDOW = 40_000_000


def kinematics_parameters(recording):
    """kinematics_node's parameters in the recording: its defaults and the recorded overrides."""
    from catheter_kinematics.kinematics_node import CONTROL_PARAMETERS
    params = {name: spec.default for name, spec in CONTROL_PARAMETERS.items()}
    graph = json.loads(recording.info.custom_data['graph'])
    params.update({k: v for k, v in graph['kinematics_node'].items() if k != 'use_sim_time'})
    return params


def build_loop(recording, **overrides):
    from catheter_kinematics.loop import build_loop as build
    model = CatheterModel(robot_description.default())
    return build(model, {**kinematics_parameters(recording), **overrides})


@dataclasses.dataclass
class Result:
    ticks: int = 0
    rack_error: float = 0.0          # m, largest |offline - recorded| rack_command position
    state_error: float = 0.0         # rad or m, largest difference of the catheter_state numbers
    discrete_mismatches: list = dataclasses.field(default_factory=list)   # mode, limits
    problems: list = dataclasses.field(default_factory=list)              # unexplained data
    first_difference: int = None     # ns, the first tick that differs by more than TOLERANCE

    def matches(self, tolerance=TOLERANCE):
        return (self.ticks > 0 and not self.problems and not self.discrete_mismatches
                and self.rack_error <= tolerance and self.state_error <= tolerance)

    def summary(self):
        text = (f'{self.ticks} ticks, rack error {self.rack_error:.2e} m, '
                f'state error {self.state_error:.2e}')
        if self.first_difference is not None:
            text += f' (from the tick at {self.first_difference * 1e-9:.3f} s)'
        if self.discrete_mismatches:
            text += f', {len(self.discrete_mismatches)} mode/limit mismatches, first: ' \
                    f'{self.discrete_mismatches[0]}'
        if self.problems:
            text += f', problems: {self.problems[:3]}'
        return text


def _report_numbers(report):
    return np.concatenate([report.bend_angles, report.bend_planes, report.u, report.v,
                           report.curvatures, report.lengths, [report.insertion],
                           report.tip_position, np.asarray(report.tip_orientation)])


def _message_numbers(segments, insertion, pose):
    per_segment = [[s.bend_angle for s in segments], [s.bend_plane for s in segments],
                   [s.u for s in segments], [s.v for s in segments],
                   [s.curvature for s in segments], [s.length for s in segments]]
    return np.concatenate([np.ravel(per_segment), [insertion],
                           [pose.position.x, pose.position.y, pose.position.z],
                           [pose.orientation.x, pose.orientation.y, pose.orientation.z,
                            pose.orientation.w]])


def replay(path, **parameter_overrides):
    """Replay the golden bag at ``path``; returns a Result. Overrides change kinematics parameters."""
    recording = path if isinstance(path, Recording) else Recording(path)
    loop = build_loop(recording, **parameter_overrides)
    model = loop.model
    result = Result()

    clock = recording.clock()
    inputs = sorted([(t, topic, m) for topic in replaying.INPUT_TOPICS
                     for t, m in recording.logged(topic)], key=lambda item: item[0])
    commands = recording.by_stamp('rack_command')
    feedback = sorted(((stamp_ns(m.header.stamp), positions(m))
                       for m in recording.messages('joint_states')), key=lambda item: item[0])
    feedback_stamps = [stamp for stamp, _ in feedback]
    # Until the first joint_states kinematics_node says 'waiting' with no segments: not a tick.
    states = sorted((m for m in recording.messages('catheter_state') if m.commanded),
                    key=lambda m: stamp_ns(m.header.stamp))
    if not states:
        result.problems.append('no catheter_state recorded')
        return result

    next_input = 0
    for state in states:
        tick = stamp_ns(state.header.stamp)
        # 1. the inputs logged up to this tick arrived, in order
        while next_input < len(inputs) and inputs[next_input][0] <= tick:
            log_time, topic, message = inputs[next_input]
            next_input += 1
            # the last /clock step before it (the first step: the start itself)
            now = int(clock[max(0, bisect.bisect_left(clock, log_time) - 1)])
            stamp = stamp_ns(message.header.stamp)
            if topic == 'tip_velocity':
                linear = message.twist.linear
                refused = loop.accept_tip_velocity([linear.x, linear.y, linear.z],
                                                   message.header.frame_id, stamp, now)
            else:
                refused = loop.accept_bend_velocity(list(message.u_rate), list(message.v_rate),
                                                    message.insertion_rate, stamp, now)
            if refused:
                result.problems.append(f'input at {log_time} refused: {refused}')
        # 2. the feedback this tick used
        measured_q = np.ravel([[s.u, s.v] for s in state.measured])
        low = bisect.bisect_left(feedback_stamps, tick - FEEDBACK_WINDOW)
        high = bisect.bisect_right(feedback_stamps, tick + FEEDBACK_WINDOW)
        nearest_first = sorted(feedback[low:high], key=lambda f: (abs(f[0] - tick), f[0] > tick))
        for _, racks in nearest_first:
            if np.max(np.abs(model.configuration_from_racks(racks) - measured_q)) <= FEEDBACK_MATCH:
                loop.set_measured(racks)
                break
        else:
            result.problems.append(f'no recorded joint_states explains the measured state at {tick}')
            return result
        # 3. the tick, and what it published
        out = loop.step(tick)
        result.ticks += 1
        recorded_command = commands.get(tick)
        if recorded_command is None:
            # A tick at the held start clock may come before the recorder matched
            # rack_command (volatile); its latched catheter_state is compared below.
            if result.ticks > 1:
                result.problems.append(f'no rack_command recorded at {tick}')
                return result
            rack_error = 0.0
        else:
            rack_error = float(np.max(np.abs(out.rack_command - positions(recorded_command))))
        numbers = np.concatenate([_report_numbers(out.commanded), _report_numbers(out.measured)])
        recorded = np.concatenate([
            _message_numbers(state.commanded, state.insertion_commanded, state.tip_pose_commanded),
            _message_numbers(state.measured, state.insertion_measured, state.tip_pose_measured)])
        state_error = float(np.max(np.abs(numbers - recorded)))
        if result.first_difference is None and max(rack_error, state_error) > TOLERANCE:
            result.first_difference = tick
        result.rack_error = max(result.rack_error, rack_error)
        result.state_error = max(result.state_error, state_error)
        if out.mode != state.mode or list(out.active_limits) != list(state.active_limits):
            result.discrete_mismatches.append(
                (tick, (out.mode, list(out.active_limits)), (state.mode, list(state.active_limits))))
    return result

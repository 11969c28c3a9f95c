"""kinematics_node's tick without ROS: which command is in force, the command
timeout, the controller step, the following limits, the insertion stage, and
what is published (rack_command positions and the catheter state).

The re-arm rule: after start and after any command timeout the loop is
*disarmed*: a non-zero command is ignored (the racks hold) until a fresh
zero command arrives. Feedback that stops for longer than the timeout (a
killed driver) disarms too, when the node passes the arrival times. A
teleop sends one zero when its deadman is released and zeros for 0.1 s
when it is pressed (joystick_node, keyboard_node), so a command
stream that comes back by itself (a restarted kinematics_node, a restored
network link, the operator still holding the deadman) moves nothing until
the operator lets go and presses again.

kinematics_node feeds it what it receives (converted to arrays) and its
clock, and publishes what a tick returns; the offline replay of a recorded
session (tests/replay/bag_replay.py) feeds it the same from a bag, so both run
exactly this code. Times are int nanoseconds of the node's clock (sim time
under ``use_sim_time``). No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from catheter_common.names import (FRAME_BASE, FRAME_TIP, MODE_BEND, MODE_HOLD, MODE_HOMING,
                                   MODE_TIP, MODE_WAITING)

from .control import BacklashCompensator, ControllerSettings, ResolvedRateController, StepResult
from .insertion import InsertionAxis, InsertionLimits
from .model import CatheterModel, quaternion_from_rotation
from .tip_feedback import TipFeedback

__all__ = ['MODE_WAITING', 'MODE_HOLD', 'MODE_TIP', 'MODE_BEND', 'MODE_HOMING', 'MAX_STEP_PERIODS',
           'WAITING_FOR_ZERO', 'Command', 'ConfigurationReport', 'Tick', 'ControlLoop', 'build_loop']

MAX_STEP_PERIODS = 5  # longest control step, in periods

# Why a non-zero command is ignored while the loop is disarmed (log and diagnostic text).
WAITING_FOR_ZERO = 'waiting for a fresh deadman press (a zero command) after start or a command timeout'

_NS = 1e-9


@dataclass(frozen=True)
class Command:
    """An accepted operator command.

    ``kind`` is ``'tip'`` (``values``: tip velocity, m/s, in ``frame``) or
    ``'bend'`` (``values``: per-segment (u, v) rates, rad/s, flattened, then
    the insertion rate, m/s, with a stage); ``time`` (ns) is when it was
    sampled, from which the timeout runs.
    """

    kind: str
    values: np.ndarray
    frame: str
    time: int


@dataclass(frozen=True)
class ConfigurationReport:
    """What catheter_state says about one configuration: per segment, and the tip pose."""

    bend_angles: np.ndarray
    bend_planes: np.ndarray
    u: np.ndarray
    v: np.ndarray
    curvatures: np.ndarray
    lengths: np.ndarray
    insertion: float               # m
    tip_position: np.ndarray       # m, in catheter_base
    tip_orientation: tuple         # unit quaternion (x, y, z, w)


class Tick:
    """What one tick publishes: ``rack_command`` positions (m, the stage last) and the state.

    ``commanded`` and ``measured`` (ConfigurationReport) are worked out when first read, so
    that rack_command can leave before the forward kinematics of catheter_state is done.
    """

    def __init__(self, stamp, rack_command, active_limits, mode, reports):
        self.stamp = stamp
        self.rack_command = rack_command
        self.active_limits = active_limits
        self.mode = mode
        self._reports = reports   # () -> (commanded, measured)
        self._reported = None

    def _both(self):
        if self._reported is None:
            self._reported = self._reports()
        return self._reported

    @property
    def commanded(self) -> ConfigurationReport:
        return self._both()[0]

    @property
    def measured(self) -> ConfigurationReport:
        return self._both()[1]


def build_loop(model, params, stage_parameters=None, feedback=None):
    """The loop kinematics_node runs with its parameters.

    ``params``: the control parameters by name (``rate``, ``command_timeout``,
    ``damping``, ``segment_weights``, ``following_window``, ``home_speed``,
    ``max_tip_speed``, ``max_bend_rate``, ``backlash_take_up_share``); ``stage_parameters``: None, or the
    insertion stage's parameters by name (``insertion_joint``,
    ``insertion_limits``, ``insertion_max_speed``,
    ``insertion_following_window``); ``feedback``: None (open loop), or the
    closed loop's FeedbackSettings (without a stage it corrects across the
    tip's axis only: ``TipFeedback``'s ``axial``). Raises ValueError with a
    message that names the parameter.
    """
    try:
        controller = ResolvedRateController(model, ControllerSettings(
            damping=params['damping'], segment_weights=tuple(params['segment_weights']),
            following_window=params['following_window'], home_speed=params['home_speed']))
    except ValueError as exc:
        raise ValueError(f'controller: parameter {exc}') from None
    limits = None
    joint = (stage_parameters or {}).get('insertion_joint') or None
    if joint:
        if joint in model.robot.actuator_names:
            raise ValueError(f"parameter 'insertion_joint': {joint!r} is also an actuator name")
        if len(stage_parameters['insertion_limits']) != 2:
            raise ValueError("parameter 'insertion_limits': expected [lower, upper], "
                             f"got {list(stage_parameters['insertion_limits'])}")
        try:
            limits = InsertionLimits(*stage_parameters['insertion_limits'],
                                     stage_parameters['insertion_max_speed'],
                                     stage_parameters['insertion_following_window'])
        except ValueError as exc:
            raise ValueError(f'insertion stage: parameter {exc}') from None
    feedback = TipFeedback(feedback, axial=bool(joint)) if feedback is not None else None
    try:
        return ControlLoop(model, controller, 1.0 / params['rate'], params['command_timeout'],
                           params['max_tip_speed'], params['max_bend_rate'], joint, limits, feedback,
                           params['backlash_take_up_share'])
    except ValueError as exc:
        raise ValueError(f'backlash compensation: parameter {exc}') from None


class ControlLoop:
    """The state and per-tick logic of kinematics_node.

    Parameters
    ----------
    model : CatheterModel
    controller : ResolvedRateController
    period : float
        Timer period, s: a step never integrates more than MAX_STEP_PERIODS
        of them (a stalled process or a clock jump, such as a looping bag).
    command_timeout : float
        A command sampled longer ago than this (s) counts as zero: hold, and
        disarm: motion resumes only after a fresh zero command (see the
        module docstring).
    max_tip_speed : float
        A faster tip velocity or insertion rate (m/s) is refused as absurd.
    max_bend_rate : float
        A faster bend rate (rad/s) is refused as absurd.
    insertion_joint : str or None
        Joint name of the insertion stage (None: none fitted).
    insertion_limits : InsertionLimits or None
        Its travel, speed and following window.
    feedback : TipFeedback or None
        The closed loop on tip_pose for tip-velocity commands (None: open
        loop); the bend mode stays open loop.
    backlash_take_up_share : float
        The least share of a reversing rack's speed its play's take-up gets
        (``BacklashCompensator``; 0: only what the step leaves).
    """

    def __init__(self, model: CatheterModel, controller: ResolvedRateController, period: float,
                 command_timeout: float, max_tip_speed: float, max_bend_rate: float,
                 insertion_joint=None, insertion_limits=None, feedback=None, backlash_take_up_share=0.0):
        self.model = model
        self.controller = controller
        self.backlash = BacklashCompensator(model, backlash_take_up_share)
        self.insertion_joint = insertion_joint
        self.insertion_limits = insertion_limits
        self.feedback = feedback
        self.period = float(period)
        self.command_timeout = float(command_timeout)
        self.max_tip_speed = float(max_tip_speed)
        self.max_bend_rate = float(max_bend_rate)
        self.measured = None           # measured racks, m (None until the first joint_states)
        self.measured_insertion = 0.0  # m (0 without a stage)
        self.measured_time = None      # ns of the newest feedback, if the caller says (set_measured)
        self.configuration = None      # commanded q, rad
        self.racks = None              # tendon-map racks of the commanded q, m
        self.insertion_axis = None     # InsertionAxis, from the first joint_states
        self.command = None            # the newest accepted Command
        self.new_command = False       # a command was accepted since the last step
        self.armed = False             # a fresh zero came since start or the last timeout
        self.ignored = 0               # non-zero commands ignored while disarmed, in all
        self.waiting = 0               # ... since the loop was last disarmed
        self.homing = False
        self.active_limits = ()
        self.mode = MODE_WAITING
        self.last_step = None
        self._reports = {}             # (q bytes, insertion) -> its report, of the last tick
        self.events = []               # (kind, detail) for the node to report; it empties the list

    @property
    def insertion(self):
        """Commanded insertion, m (0 without a stage)."""
        return self.insertion_axis.position if self.insertion_axis is not None else 0.0

    # -- inputs -------------------------------------------------------------

    @staticmethod
    def command_time(stamp, now):
        """When a command was sampled: its stamp, or ``now`` if unstamped or from the future."""
        return stamp if 0 < stamp <= now else now

    def accept_tip_velocity(self, velocity, frame, stamp, now):
        """A tip_velocity sample (m/s in ``frame``; stamp and now in ns) arrived.

        Returns None when it became the command, else why it was refused (the
        last safe state holds).
        """
        velocity = np.asarray(velocity, dtype=float)
        if frame not in (FRAME_BASE, FRAME_TIP):
            return f'frame {frame!r} is neither {FRAME_BASE!r} nor {FRAME_TIP!r}'
        if not np.all(np.isfinite(velocity)):
            return f'velocity {velocity.tolist()} is not finite'
        speed = float(np.linalg.norm(velocity))
        if speed > self.max_tip_speed:
            return f'speed {speed:.4g} m/s is above max_tip_speed {self.max_tip_speed:g} m/s'
        self._accept('tip', velocity, frame, stamp, now)
        return None

    def accept_bend_velocity(self, u_rates, v_rates, insertion_rate, stamp, now):
        """A bend_velocity sample (rad/s per segment, m/s) arrived; None or why it was refused."""
        n = self.model.n_segments
        if len(u_rates) != n or len(v_rates) != n:
            return f'{len(u_rates)} u_rate and {len(v_rates)} v_rate values for {n} segments'
        rates = np.column_stack([np.asarray(u_rates, dtype=float),
                                 np.asarray(v_rates, dtype=float)]).reshape(-1)
        if not np.all(np.isfinite(rates)):
            return f'rates {rates.tolist()} are not finite'
        fastest = float(np.max(np.abs(rates)))
        if fastest > self.max_bend_rate:
            return f'rate {fastest:.4g} rad/s is above max_bend_rate {self.max_bend_rate:g} rad/s'
        if not math.isfinite(insertion_rate):
            return f'insertion_rate {insertion_rate} is not finite'
        if abs(insertion_rate) > self.max_tip_speed:
            return (f'insertion_rate {insertion_rate:.4g} m/s is above max_tip_speed '
                    f'{self.max_tip_speed:g} m/s')
        # without a stage, insertion_rate has nothing to move and is ignored
        values = np.append(rates, insertion_rate) if self.insertion_joint else rates
        self._accept('bend', values, '', stamp, now)
        return None

    def _accept(self, kind, values, frame, stamp, now):
        command = Command(kind, values, frame, self.command_time(stamp, now))
        moving = bool(np.any(values != 0.0))
        # A command that timed out since the last step disarms now, before this one is judged:
        # a stream that resumes just past the timeout, ahead of the next tick, must not go on.
        self._command_in_force(now)
        if self.homing and moving:
            self.homing = False
            self.events.append(('info', 'homing interrupted by an operator command'))
        if not self.armed:
            if moving:
                # a stream that came back by itself: hold until the operator lets go
                self.ignored += 1
                self.waiting += 1
                self.events.append(('held', (f'{kind}_velocity', WAITING_FOR_ZERO)))
                return
            if (now - command.time) * _NS > self.command_timeout:
                return  # a stale zero says nothing about the deadman now
            self.armed = True
            if self.waiting:
                self.events.append(('info', f'zero command after {self.waiting} ignored: armed again'))
            self.waiting = 0
        self.command = command
        self.new_command = True

    def accept_tip_pose(self, position, quaternion, now):
        """A tip_pose sample (m, unit quaternion, catheter_base) arrived at ``now`` (ns).

        Returns None if accepted (or no closed loop is configured), else why
        it was refused; the loop is then open until tip_pose is consistent again.
        """
        if self.feedback is None:
            return None
        refused = self.feedback.measure(position, quaternion, now)
        self._feedback_events()
        return refused

    def _feedback_events(self):
        self.events.extend(self.feedback.events)
        self.feedback.events.clear()

    def set_measured(self, positions, now=None):
        """The newest measured joints (m): the racks in actuator order, then the stage if fitted.

        ``now`` (ns), when given, is when they arrived: feedback older than the
        command timeout then holds and disarms (the driver stopped answering).
        """
        positions = np.asarray(positions, dtype=float)
        self.measured_time = now
        if self.insertion_joint:
            self.measured_insertion = float(positions[-1])
            positions = positions[:-1]
        self.measured = positions

    def start_homing(self):
        """Back to straight at the home speed; False (nothing changes) without feedback yet."""
        if self.measured is None:
            return False
        self.homing = True
        self.command = None
        return True

    # -- the tick -----------------------------------------------------------

    def step_for_command(self, now):
        """Event stepping: the step of a command accepted since the last step, at once.

        Returns the Tick, or None when there is nothing new or no time passed since
        the last step (under a stepped sim clock, a command that arrives while the
        clock still reads the last tick waits for the next one, as with timer
        stepping). The step's dt is the time since the previous step, so every
        speed limit holds over any window, however the commands arrive.
        """
        if not self.new_command or self.last_step is None or now <= self.last_step:
            return None
        return self.step(now)

    def step(self, now):
        """One timer tick at ``now`` (ns): the Tick to publish, or None before any feedback.

        A ValueError of the controller (a last guard: commands are checked on
        arrival) drops the command and holds, and adds a ``('refused',
        (input name, reason))`` event for the node to report.
        """
        if self.measured is None:
            return None
        self.new_command = False
        if self.configuration is None:
            # Start from what the racks are: no jump.
            self.configuration = self.model.configuration_from_racks(
                self.backlash.tendon_racks(self.measured))
            self.racks = self.model.racks_from_configuration(self.configuration)
            if self.insertion_joint:
                self.insertion_axis = InsertionAxis(self.insertion_limits, self.measured_insertion)
            self.last_step = now
        dt = (now - self.last_step) * _NS
        self.last_step = now
        # A stalled process or a clock jump (a looping bag) must not make a big
        # step; a timer a few periods late on a loaded machine still keeps time.
        dt = min(dt, MAX_STEP_PERIODS * self.period)
        result, stage_rate = self._control_step(now, dt)
        limits = set()
        if result is not None:
            self.configuration = result.configuration
            racks = self.backlash.command(self.racks, result.racks, dt)
            self.racks = result.racks
            limits.update(result.active_limits)
        else:
            racks = self.racks + self.backlash.offset
        if self.insertion_axis is not None and dt > 0.0:
            limits.update(self.insertion_axis.step(stage_rate, dt, self.measured_insertion))
        self.active_limits = tuple(sorted(limits))
        command = [float(p) for p in racks] + ([self.insertion] if self.insertion_joint else [])
        measured_q = self.model.configuration_from_racks(self.backlash.tendon_racks(self.measured))
        commanded = (self.configuration, self.insertion)
        measured = (measured_q, self.measured_insertion)
        return Tick(now, np.array(command), self.active_limits, self.mode,
                    lambda: self._tick_reports(commanded, measured))

    def _take_up_first(self, result, dt):
        """The step, shortened (same direction) so that reversing racks take up their play first.

        While a pinion crosses its play the tendons do not move: a step that
        spent a reversing rack's whole speed on the tendon map would leave the
        play untaken and the tendons a play behind the model (see
        ``BacklashCompensator.take_up_share``). A shorter step towards the
        same configuration keeps every limit (each limit set is convex and
        contains the present state).
        """
        share = self.backlash.take_up_share(self.racks, result.racks, dt)
        if share >= 1.0:
            return result
        configuration = self.configuration + share * (result.configuration - self.configuration)
        slowed = {f'{self.model.robot.actuator_names[i]}.speed'
                  for i in np.flatnonzero(self.backlash.slowing)}
        return StepResult(configuration, self.model.racks_from_configuration(configuration),
                          tuple(sorted(set(result.active_limits) | slowed)))

    def _tick_reports(self, *configurations):
        """The reports of ``configurations`` ((q, insertion) each); one that the last tick
        reported too (the racks holding, the servos at rest) is not computed again."""
        keys = [(np.asarray(q, dtype=float).tobytes(), float(insertion))
                for q, insertion in configurations]
        known, self._reports = self._reports, {}
        for key, (q, insertion) in zip(keys, configurations):
            if key not in self._reports:
                self._reports[key] = known.get(key) or self.report(q, insertion)
        return [self._reports[key] for key in keys]

    def _control_step(self, now, dt):
        """One step of the current mode: (StepResult or None to hold, stage rate m/s)."""
        if dt <= 0.0:
            return None, 0.0
        measured = self.backlash.tendon_racks(self.measured)
        self._hold_if_feedback_lost(now)
        fresh = self._command_in_force(now)
        try:
            if self.feedback is not None:
                self.feedback.check(now)   # a stale tip_pose opens the loop (and says so) at once
                if not (fresh and self.command.kind == 'tip' and not self.homing):
                    self.feedback.release()
                self._feedback_events()
            if self.homing:
                return self._homing_step(dt, measured)
            if not fresh:
                self.mode = MODE_HOLD
                return None, 0.0
            if self.command.kind == 'tip':
                return self._tip_step(dt, measured, now)
            return self._bend_step(dt, measured)
        except ValueError as exc:  # checked on arrival; a last guard, never a motion
            return self._refuse(exc)

    def _hold_if_feedback_lost(self, now):
        """No joint_states for longer than the timeout (a killed driver): drop the command, disarm."""
        if (self.measured_time is not None and self.armed
                and (now - self.measured_time) * _NS > self.command_timeout):
            self.events.append(('info', 'no joint_states for longer than command_timeout: holding; '
                                        'motion resumes after a zero command (a fresh deadman press)'))
            self.command, self.armed = None, False

    def _command_in_force(self, now):
        """Whether a command is in force at ``now``; a timed-out one is dropped, and disarms."""
        if self.command is None:
            return False
        if (now - self.command.time) * _NS <= self.command_timeout:
            return True
        # the stream stopped (deadman released, teleop killed, link cut): hold and disarm
        if np.any(self.command.values != 0.0):  # a released deadman ends on a zero: no news
            self.events.append(('info', 'command timeout in motion: holding; motion resumes '
                                        'after a zero command (a fresh deadman press)'))
        self.command = None
        self.armed = False
        return False

    def _homing_step(self, dt, measured):
        """The bends towards straight; the stage stays where it is."""
        self.mode = MODE_HOMING
        result = self._take_up_first(self.controller.homing_step(self.configuration, dt, measured), dt)
        if not np.any(result.configuration):
            self.homing = False
            self.events.append(('info', 'homed: straight'))
        return result, 0.0

    def _tip_step(self, dt, measured, now):
        """The tip velocity command (plus the closed loop's correction); with a stage, its z goes to the stage."""
        self.mode = MODE_TIP
        values, stage_rate = self.command.values, 0.0
        if self.feedback is not None:
            values = values + self._correction(values, dt, now)
        if self.insertion_joint:
            # z (the tip's axis, or the stage's in catheter_base) is the
            # operator's forward/back: the stage's; the bends do x/y
            stage_rate, values = float(values[2]), np.array([values[0], values[1], 0.0])
        return self._take_up_first(self.controller.tip_velocity_step(
            self.configuration, values, dt, frame=self.command.frame,
            measured_racks=measured), dt), stage_rate

    def _correction(self, values, dt, now):
        """The closed loop's correction in the command's frame (zero while the loop is open)."""
        tip_frame = self.command.frame == FRAME_TIP
        correction = self.feedback.correction(values, tip_frame, dt, now)
        self._feedback_events()
        if correction is None:
            return np.zeros(3)
        if tip_frame:   # the controller turns catheter_tip commands by the model's tip orientation
            rotation, _, _ = self.model.tip_position_and_jacobian(self.configuration)
            return rotation.T @ correction
        return correction

    def _bend_step(self, dt, measured):
        """The bend rates command; with a stage, its last value is the insertion rate."""
        self.mode = MODE_BEND
        values, n_dof = self.command.values, self.model.n_dof
        stage_rate = float(values[n_dof]) if self.insertion_joint else 0.0
        return self._take_up_first(self.controller.bend_rate_step(
            self.configuration, values[:n_dof], dt, measured), dt), stage_rate

    def _refuse(self, exc):
        """A controller ValueError: report it, drop the command (and homing) and hold."""
        source = f'{self.command.kind}_velocity' if self.command else 'joint_states'
        self.events.append(('refused', (source, str(exc))))
        self.command = None
        self.homing = False
        self.mode = MODE_HOLD
        return None, 0.0

    def report(self, q, insertion=0.0):
        """The catheter_state content of configuration ``q`` at ``insertion`` (m)."""
        model = self.model
        angles = model.bend_angles(q)
        b = np.asarray(q, dtype=float).reshape(-1, 2)
        pose = model.tip_pose(q, insertion)
        return ConfigurationReport(
            bend_angles=angles, bend_planes=model.bend_planes(q), u=b[:, 0].copy(), v=b[:, 1].copy(),
            curvatures=angles / model.lengths, lengths=np.asarray(model.lengths, dtype=float),
            insertion=float(insertion), tip_position=pose[:3, 3].copy(),
            tip_orientation=quaternion_from_rotation(pose[:3, :3]))

"""Transmission calibration from a tracker: holds of the racks, the tip they put, a fit (no rclpy).

A *hold* is a stretch where kinematics_node's rack_command stays still; once
the catheter has settled, the tracker's tip_pose over the rest of the hold is
averaged into one :class:`Sample`: the commanded racks, the side each rack
last came from, the insertion and the measured tip. The fit finds the
transmission that explains the samples through the constant-curvature model:

    q = M(gains, carryover)^+ tendon_loads(load(racks, backlash)),   tip = FK(q, insertion)

with per-rack ``transmission_gains``, per-pair ``backlash`` (the tendons
follow the commanded rack only once it has taken up the play: ``load`` is
the play replayed over every reversal of the commands since the start; the
commanded racks already hold kinematics_node's compensation, so the fit
sees the whole play),
per-segment ``bend_carryover`` (see ``model.tendon_matrix``) and one
``pretension_stretch`` for every pair (see ``model.CatheterModel.tendon_loads``), by damped
Gauss-Newton on the tip's position and heading. A share of the holds is kept
out of the fit, and the tip error on them is what the calibration reports,
before (the parameters it started from) and after.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .model import CatheterModel
from .robot import RobotDescription, from_dict, to_dict

__all__ = [
    'CalibrationRefused',
    'Calibration',
    'Holds',
    'Sample',
    'Sweep',
    'TipErrors',
    'calibrate',
    'holds',
    'loads',
    'parameter_file',
    'sweep_targets',
]

HEADING_WEIGHT = 0.05   # m per unit of heading difference: 1 rad of heading weighs as 50 mm
STILL = 1e-7            # m: a rack that moved less than this between two commands is still
MIN_GAIN = 0.02         # a fitted gain below this is no transmission, the fit failed
# A fit is worth writing when it lowers the held-out RMS position error below
# this share of the present parameters' (less is the tracker's noise).
LEAST_IMPROVEMENT = 0.9
AVERAGED = 0.3          # s of tracker samples after the settling a hold needs at least


class CalibrationRefused(Exception):
    """The data cannot give a calibration: too few or too noisy holds, or no better fit."""


@dataclass(frozen=True)
class Sample:
    """One settled hold: the commanded racks (m), where they came from, where the tip was."""

    racks: np.ndarray       # m, rack_command in actuator order (kinematics_node's, compensation included)
    turn: np.ndarray        # per rack: the index of this hold's command in Holds.turns
    side: np.ndarray        # +1 / -1: the direction of each rack's last motion; 0 never moved
    insertion: float        # m, the stage (0 without one)
    position: np.ndarray    # m, the tip in catheter_base, averaged over the hold
    heading: np.ndarray     # unit z axis of the tip in catheter_base, averaged
    spread: float           # m, RMS distance of the tracker's positions from their mean
    angle_spread: float     # rad, RMS angle of the tracker's headings from their mean
    count: int              # tracker samples averaged


@dataclass(frozen=True)
class Holds:
    """The settled holds of a recording, and each rack's commands where it reversed (for the play)."""

    samples: list
    turns: list             # per rack: its commanded positions at the start, each reversal and each hold


def holds(rack_times, racks, pose_times, poses, n_actuators, settle=0.6, least=AVERAGED, least_poses=5) -> Holds:
    """The Holds of a recording.

    ``rack_times`` (s, ascending) and ``racks`` (rows: the racks in actuator
    order, then the insertion if there is a stage, m); ``pose_times`` (s) and
    ``poses`` (4x4 tip poses in catheter_base). A hold is a run of equal
    commands; the tip poses from ``settle`` s after it began to its end are
    averaged if they span at least ``least`` s and number ``least_poses``.
    """
    if len(rack_times) < 2 or len(pose_times) == 0:
        return Holds([], [])
    rack_times = np.asarray(rack_times, dtype=float)
    racks = np.asarray(racks, dtype=float)
    pose_times = np.asarray(pose_times, dtype=float)
    poses = np.asarray(poses, dtype=float)
    moved = np.any(np.abs(np.diff(racks, axis=0)) > STILL, axis=1)
    # runs of unchanged commands: [start, end) indices into rack_times
    breaks = np.flatnonzero(moved) + 1
    starts = np.concatenate([[0], breaks])
    ends = np.concatenate([breaks, [len(rack_times)]])
    side = np.zeros(n_actuators)
    turns = [[racks[0, i]] for i in range(n_actuators)]
    samples = []
    for start, end in zip(starts, ends):
        if start > 0:
            step = racks[start, :n_actuators] - racks[start - 1, :n_actuators]
            new_side = np.where(step > STILL, 1.0, np.where(step < -STILL, -1.0, side))
            for i in np.flatnonzero((new_side != side) & (side != 0)):
                turns[i].append(racks[start - 1, i])   # where rack i reversed
            side = new_side
        begin, finish = rack_times[start] + settle, rack_times[end - 1]
        inside = (pose_times >= begin) & (pose_times <= finish)
        if finish - begin < least or np.count_nonzero(inside) < least_poses:
            continue
        for i in range(n_actuators):
            turns[i].append(racks[start, i])
        positions, headings = poses[inside, :3, 3], poses[inside, :3, 2]
        mean_position = positions.mean(axis=0)
        mean_heading = headings.mean(axis=0)
        mean_heading /= np.linalg.norm(mean_heading)
        angles = np.arccos(np.clip(headings @ mean_heading, -1.0, 1.0))
        samples.append(Sample(
            racks[start, :n_actuators].copy(), np.array([len(t) - 1 for t in turns]), side.copy(),
            float(racks[start, n_actuators]) if racks.shape[1] > n_actuators else 0.0,
            mean_position, mean_heading,
            float(np.sqrt(np.mean(np.sum((positions - mean_position) ** 2, axis=1)))),
            float(np.sqrt(np.mean(angles ** 2))), int(np.count_nonzero(inside))))
    return Holds(samples, [np.array(t) for t in turns])


def loads(turns, backlash):
    """Per rack, where its tendons are after each entry of ``turns`` (m): the play replayed.

    The tendons start centred on the first command and move only when the
    rack pushes them: at most half the play from the command.
    """
    out = []
    for points, play in zip(turns, backlash):
        half, load, row = play / 2, points[0], np.empty(len(points))
        for k, command in enumerate(points):
            load = min(max(load, command - half), command + half)
            row[k] = load
        out.append(row)
    return out


@dataclass(frozen=True)
class TipErrors:
    """Tip errors of a transmission over some samples: position (m) and heading (rad)."""

    position: np.ndarray
    heading: np.ndarray

    @property
    def position_max(self):
        return float(np.max(self.position))

    @property
    def position_rms(self):
        return float(np.sqrt(np.mean(self.position ** 2)))

    @property
    def heading_max(self):
        return float(np.max(self.heading))

    @property
    def heading_rms(self):
        return float(np.sqrt(np.mean(self.heading ** 2)))

    def line(self):
        return (f'position max {self.position_max * 1e3:.2f} mm, RMS {self.position_rms * 1e3:.2f} mm; '
                f'heading max {math.degrees(self.heading_max):.2f} deg, RMS {math.degrees(self.heading_rms):.2f} deg')


class _Transmission:
    """The fitted parameters as one vector: log gains, backlash in mm, carryover of all but the distal
    segment, and (if fitted) one pretension stretch in mm for every pair."""

    def __init__(self, robot: RobotDescription, fit_backlash, fit_pretension=True):
        self.values = to_dict(robot)
        self.n_act = robot.n_actuators
        self.n_carry = robot.n_segments - 1
        self.fit_backlash = np.asarray(fit_backlash, dtype=bool)
        self.fit_pretension = bool(fit_pretension)

    @property
    def size(self):
        return self.n_act + int(np.count_nonzero(self.fit_backlash)) + self.n_carry + self.fit_pretension

    def vector(self, values):
        stretch = [1e3 * float(np.mean(values['pretension_stretch']))] if self.fit_pretension else []
        return np.concatenate([np.log(values['transmission_gains']),
                               1e3 * np.asarray(values['backlash'])[self.fit_backlash],
                               values['bend_carryover'][:self.n_carry], stretch])

    def values_of(self, x):
        backlash = np.array(self.values['backlash'], dtype=float)
        fitted = np.count_nonzero(self.fit_backlash)
        backlash[self.fit_backlash] = 1e-3 * x[self.n_act:self.n_act + fitted]
        start = self.n_act + fitted
        carry = list(x[start:start + self.n_carry]) + [0.0]
        stretch = ([1e-3 * float(x[-1])] * self.n_act if self.fit_pretension
                   else list(self.values['pretension_stretch']))
        return {**self.values, 'transmission_gains': list(np.exp(x[:self.n_act])),
                'backlash': list(backlash), 'bend_carryover': carry, 'pretension_stretch': stretch}


def _prediction(values, samples, turns):
    """Model tips (positions, headings) of ``samples`` under a parameter dict; None if it is no robot."""
    try:
        model = CatheterModel(from_dict(values))
    except ValueError:   # a step of the fit beyond a range of the description
        return None
    load = loads(turns, values['backlash'])
    positions, headings = [], []
    for s in samples:
        q = model.configuration_from_racks([row[k] for row, k in zip(load, s.turn)])
        pose = model.tip_pose(q, s.insertion)
        positions.append(pose[:3, 3])
        headings.append(pose[:3, 2])
    return np.array(positions), np.array(headings)


def tip_errors(values, samples, turns) -> TipErrors:
    """How far the model under ``values`` puts the tip from where ``samples`` saw it."""
    positions, headings = _prediction(values, samples, turns)
    measured_p = np.array([s.position for s in samples])
    measured_h = np.array([s.heading for s in samples])
    return TipErrors(np.linalg.norm(positions - measured_p, axis=1),
                     np.arccos(np.clip(np.sum(headings * measured_h, axis=1), -1.0, 1.0)))


def _residuals(transmission, x, samples, turns, measured):
    values = transmission.values_of(x)
    predicted = _prediction(values, samples, turns)
    if predicted is None:
        return None
    positions, headings = predicted
    return np.concatenate([(positions - measured[0]).ravel(),
                           HEADING_WEIGHT * (headings - measured[1]).ravel()])


def _fit(transmission, x, samples, turns, iterations=100):
    """Levenberg-Marquardt on the residuals; the best x found."""
    measured = (np.array([s.position for s in samples]), np.array([s.heading for s in samples]))
    r = _residuals(transmission, x, samples, turns, measured)
    cost, damping = float(r @ r), 1e-3
    for _ in range(iterations):
        J = np.empty((r.size, x.size))
        for j in range(x.size):
            dx = np.zeros_like(x)
            dx[j] = 1e-6
            plus = _residuals(transmission, x + dx, samples, turns, measured)
            minus = _residuals(transmission, x - dx, samples, turns, measured)
            if plus is None or minus is None:   # at a bound (a carryover of 0): one-sided
                plus = r if plus is None else plus
                minus = r if minus is None else minus
                J[:, j] = (plus - minus) / 1e-6
            else:
                J[:, j] = (plus - minus) / 2e-6
        A, g = J.T @ J, J.T @ r
        improved = False
        while damping < 1e8:
            step = np.linalg.solve(A + damping * (np.diag(np.diag(A)) + 1e-12 * np.eye(x.size)), -g)
            trial = _clip(transmission, x + step)
            r_trial = _residuals(transmission, trial, samples, turns, measured)
            if r_trial is not None and float(r_trial @ r_trial) < cost:
                gain = cost - float(r_trial @ r_trial)
                x, r, cost = trial, r_trial, float(r_trial @ r_trial)
                damping = max(damping / 3, 1e-9)
                improved = True
                break
            damping *= 4
        if not improved or gain < 1e-12 * cost:
            break
    return x


def _clip(transmission, x):
    """Keep the vector inside the description's ranges: backlash >= 0, 0 <= carryover < 1, stretch >= 0."""
    x = x.copy()
    fitted = np.count_nonzero(transmission.fit_backlash)
    n, carry = transmission.n_act, transmission.n_carry
    x[n:n + fitted] = np.maximum(x[n:n + fitted], 0.0)
    x[n + fitted:n + fitted + carry] = np.clip(x[n + fitted:n + fitted + carry], 0.0, 0.95)
    if transmission.fit_pretension:
        x[-1] = max(float(x[-1]), 0.0)
    return x


@dataclass
class Calibration:
    """What ``calibrate`` found: the fitted values, the errors, and what it had to go on."""

    values: dict                      # the description with the fitted transmission (from_dict's keys)
    before: TipErrors                 # held-out errors with the parameters it started from
    after: TipErrors                  # held-out errors with the fitted ones
    fit_samples: int
    held_out_samples: int
    backlash_fitted: list = field(default_factory=list)   # per rack: seen from both sides, so fitted
    noise: float = 0.0                # m, median RMS spread of the tracker within a hold


def calibrate(robot: RobotDescription, recorded: Holds, held_out=0.25, max_noise=1e-3,
              max_angle_noise=math.radians(2.0), least_samples=None, fit_backlash=True,
              fit_pretension=True) -> Calibration:
    """Fit the transmission of ``robot`` to the ``recorded`` holds; raise CalibrationRefused saying why not.

    Every ``1 / held_out``-th sample is kept out of the fit. Refused: fewer
    fit samples than ``least_samples`` (default 1.5 times the parameters) or
    fewer than four held out; a tracker whose median spread within a hold
    exceeds ``max_noise`` (m) or ``max_angle_noise`` (rad); a fit that does
    not lower the held-out RMS position error below LEAST_IMPROVEMENT of the
    present parameters'.

    ``fit_backlash`` False keeps the description's backlash (a second pass
    over the whole range: see ``calibrate_transmission``); ``fit_pretension``
    False keeps its ``pretension_stretch`` (else one value for every pair is
    fitted).
    """
    samples, turns = recorded.samples, recorded.turns
    if not samples:
        raise CalibrationRefused('no settled holds with tip_pose samples')
    noise = float(np.median([s.spread for s in samples]))
    angle_noise = float(np.median([s.angle_spread for s in samples]))
    if noise > max_noise or angle_noise > max_angle_noise:
        raise CalibrationRefused(
            f'tip_pose too noisy: median spread within a hold {noise * 1e3:.2f} mm and '
            f'{math.degrees(angle_noise):.2f} deg (at most {max_noise * 1e3:.2f} mm and '
            f'{math.degrees(max_angle_noise):.2f} deg)')
    every = max(2, int(round(1.0 / held_out))) if held_out > 0 else 0
    test = [s for i, s in enumerate(samples) if every and i % every == every - 1]
    train = [s for i, s in enumerate(samples) if not (every and i % every == every - 1)]
    sides = np.array([s.side for s in train])
    fit_backlash = np.all([np.count_nonzero(sides == 1.0, axis=0) >= 2,
                           np.count_nonzero(sides == -1.0, axis=0) >= 2], axis=0) & bool(fit_backlash)
    transmission = _Transmission(robot, fit_backlash, fit_pretension)
    parameters = transmission.size
    least = least_samples if least_samples is not None else math.ceil(1.5 * parameters)
    if len(train) < least or len(test) < 4:
        raise CalibrationRefused(f'too few settled holds: {len(train)} to fit (at least {least}) and '
                                 f'{len(test)} held out (at least 4), of {len(samples)}')
    start = transmission.vector(transmission.values)
    fitted = _fit(transmission, _clip(transmission, start), train, turns)
    values = transmission.values_of(fitted)
    if min(values['transmission_gains']) < MIN_GAIN:
        raise CalibrationRefused(f"the fit found no transmission (gains {_rounded(values['transmission_gains'])}): "
                                 'do the racks move the tip the tracker sees?')
    before, after = tip_errors(transmission.values, test, turns), tip_errors(values, test, turns)
    if not after.position_rms < LEAST_IMPROVEMENT * before.position_rms:
        raise CalibrationRefused(
            f'the fit does not beat the present parameters on the held-out holds: RMS '
            f'{after.position_rms * 1e3:.3f} mm against {before.position_rms * 1e3:.3f} mm (it must be '
            f'below {LEAST_IMPROVEMENT:g} of it); keep them')
    return Calibration(values, before, after, len(train), len(test), [bool(b) for b in fit_backlash], noise)


def _rounded(values, digits=4):
    return [round(float(v), digits) for v in values]


def parameter_file(calibration: Calibration, node='kinematics_node', source='') -> str:
    """A ROS parameter file of the fitted transmission, to pass after kinematics.yaml."""
    v = calibration.values
    b, a = calibration.before, calibration.after
    lines = [
        f'# Transmission calibration by calibrate_transmission{": " + source if source else ""}.',
        f'# Held-out tip error ({calibration.held_out_samples} holds; {calibration.fit_samples} fitted):',
        f'#   before: {b.line()}',
        f'#   after:  {a.line()}',
        '# Pass after kinematics.yaml: --params-file kinematics.yaml --params-file <this file>',
        f'{node}:',
        '  ros__parameters:',
        f"    transmission_gains: {_rounded(v['transmission_gains'])}",
        f"    backlash: {_rounded(v['backlash'], 7)}   # m of rack travel",
        f"    bend_carryover: {_rounded(v['bend_carryover'])}",
        f"    pretension_stretch: {_rounded(v['pretension_stretch'], 7)}   # m of rack travel",
    ]
    return '\n'.join(lines) + '\n'


# -- the sweep ------------------------------------------------------------------

APPROACH_GAIN = 2.0      # 1/s: bend rate per rad still to go
ARRIVED = 0.003          # rad of each bend from the target: arrived
MOVE_GRACE = 4.0         # s a move may take beyond its distance at the largest rate


def sweep_targets(model, count, extent, seed):
    """``count`` seeded configurations, each segment's bend uniform over ``extent`` of its limit's disc."""
    rng = np.random.default_rng(seed)
    targets = []
    for _ in range(count):
        theta = extent * model.max_bend * np.sqrt(rng.uniform(0.0, 1.0, model.n_segments))
        phi = rng.uniform(-math.pi, math.pi, model.n_segments)
        targets.append(np.column_stack([theta * np.cos(phi), theta * np.sin(phi)]).ravel())
    return targets


class Sweep:
    """The bend rates of a calibration sweep: to each target, a hold there, and back to straight.

    ``rates(q, now)`` takes the commanded configuration (rad) and the time
    (s) and returns the bend rates to command (rad/s, zeros during a hold),
    or None once the sweep has ended. A move ends on arrival, or after the
    time its distance needs at ``max_rate`` plus MOVE_GRACE (a limit held it
    back): it holds wherever it is, and the fit takes what it finds.
    """

    def __init__(self, targets, max_rate, hold):
        self.targets = [np.asarray(t, dtype=float) for t in targets] + [np.zeros_like(targets[0])]
        self.max_rate, self.hold = float(max_rate), float(hold)
        self.index, self.holding = 0, False
        self.since = self.allowed = None   # when this move or hold began (s), how long the move may take

    @property
    def done(self):
        return self.index >= len(self.targets)

    def rates(self, q, now):
        if self.done:
            return None
        q = np.asarray(q, dtype=float)
        still = np.zeros_like(q)
        if self.holding:
            if now - self.since < self.hold:
                return still
            self.index, self.holding, self.since = self.index + 1, False, None
            if self.done:
                return None
        error = self.targets[self.index] - q
        largest = float(np.max(np.abs(error)))
        if self.since is None:
            self.since, self.allowed = now, MOVE_GRACE + largest / self.max_rate
        if largest < ARRIVED or now - self.since > self.allowed:
            self.holding, self.since = True, now
            return still
        rates = APPROACH_GAIN * error
        return rates * min(1.0, self.max_rate / float(np.max(np.abs(rates))))

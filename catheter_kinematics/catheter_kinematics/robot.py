"""The validated description of a multi-segment tendon-driven catheter.

No rclpy here: the kinematics node, the simulator and the tests build a
:class:`RobotDescription` from a plain dict (as read from ROS parameters or a
YAML file) or take :func:`default`, the robot of ``docs/design.md``.

Units are SI: lengths in m, angles in rad, speeds in m/s. The insertion
stage is not part of it: see ``insertion.py``. Segments are
numbered from the base (index 0 = proximal); in parameters, actuators name
their segment 1-based (``actuator_segments: [1, 1, 2, 2]``), like the
segment names ``segment_1``, ``segment_2``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from catheter_common.names import DEFAULT_ACTUATORS

__all__ = [
    'DEFAULTS',
    'Actuator',
    'RobotDescription',
    'Segment',
    'default',
    'from_dict',
    'ideal_transmission',
    'to_dict',
]


@dataclass(frozen=True)
class Segment:
    """One constant-curvature bending segment.

    Attributes
    ----------
    name : str
        ``segment_<i>`` (1-based), used in limit names.
    length : float
        Arc length in m.
    offset : float
        Rotation about z of this segment's base frame from the previous
        segment's tip frame (or from ``catheter_base`` for the first), in rad.
    pitch_radius : float
        Distance of the tendon channels from the backbone in this segment, m.
    max_bend : float
        Bend angle limit theta_max in rad, 0 < theta_max < pi.
    carryover : float
        The share of the distal segments' bend (turned into this segment's
        frame) that this segment takes on by itself, 0 <= carryover < 1: the
        distal tendons' pull bends the segments they pass through unless the
        tendons there are stiff. 0 for an ideal catheter and for the distal
        segment, which nothing passes through.
    """

    name: str
    length: float
    offset: float
    pitch_radius: float
    max_bend: float
    carryover: float = 0.0


@dataclass(frozen=True)
class Actuator:
    """One actuation unit: a pinion between two racks driving a tendon pair.

    Attributes
    ----------
    name : str
        The joint name in ``rack_command`` / ``joint_states``.
    segment : int
        0-based index of the segment where the pair's tendons end.
    angle : float
        Local angle psi (rad) of the pair's first tendon in that segment's
        base frame; the second tendon sits at psi + pi.
    direction : int
        +1 if a positive rack displacement pulls the tendon at ``angle``,
        -1 if it pulls the one at ``angle + pi`` (a unit mounted the other
        way round).
    gain : float
        Transmission gain: the share of a rack's displacement that bends its
        own segment (1 for an ideal, inextensible tendon; below 1 when the
        tendon stretches under the pull that bends it). The tendon's path
        through the proximal segments is geometry and follows at 1.
    backlash : float
        Dead band of the pair in m of rack travel (slack taken up when the
        rack reverses); 0 disables the compensation.
    travel : float
        Half travel: the rack stays within +/- travel m of its zero.
    max_speed : float
        Rack speed limit in m/s.
    pretension_stretch : float
        m of rack travel: the stretch of the pair's tendons under their
        pretension. Near straight both tendons are taut, and the rack bends
        its segment ``2 / (1 + gain)`` times as far per mm as beyond, where
        the let-out tendon is slack and the bend is ``gain`` times the rack's
        displacement plus this much (see ``model.tendon_loads``); 0: none.
    """

    name: str
    segment: int
    angle: float
    direction: int
    gain: float
    backlash: float
    travel: float
    max_speed: float
    pretension_stretch: float = 0.0


@dataclass(frozen=True)
class RobotDescription:
    """Segments (base to tip) and the actuator map; validated on creation."""

    segments: tuple[Segment, ...]
    actuators: tuple[Actuator, ...]

    def __post_init__(self) -> None:
        _validate(self)

    @property
    def n_segments(self) -> int:
        return len(self.segments)

    @property
    def n_actuators(self) -> int:
        return len(self.actuators)

    @property
    def actuator_names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.actuators)

    @property
    def segment_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.segments)

    def array(self, field: str, of: str = 'actuators') -> np.ndarray:
        """One field of every actuator (or segment) as a float array."""
        items = self.actuators if of == 'actuators' else self.segments
        return np.array([getattr(item, field) for item in items], dtype=float)


# The robot of docs/design.md and the paper. Values the paper gives: pitch radius
# (200 um channels on a 2 mm body around a 1.1 mm lumen, about 0.78 mm), the
# bend limits (38 and 36 deg), the 45 deg offset of segment 2 and the 6 cm rack
# travel. Our choices: segment lengths (70 + 50 mm, the 12 cm steerable tip of
# the paper's FEM study, the softer distal segment the shorter) and the rack
# speed limit (1 mm/s, about 1.3 rad/s of bend at 0.78 mm).
DEFAULTS: dict[str, Any] = {
    'segment_lengths': [0.070, 0.050],
    'segment_offsets': [0.0, math.radians(45.0)],
    'pitch_radii': [0.00078, 0.00078],
    'bend_limits': [math.radians(38.0), math.radians(36.0)],
    'bend_carryover': 0.0,          # every segment (a list: one per segment)
    'actuator_names': list(DEFAULT_ACTUATORS),
    'actuator_segments': [1, 1, 2, 2],
    'actuator_angles': [0.0, math.pi / 2, 0.0, math.pi / 2],
    'actuator_directions': [1, 1, 1, 1],
    'transmission_gains': [1.0, 1.0, 1.0, 1.0],
    'backlash': [0.0, 0.0, 0.0, 0.0],
    'pretension_stretch': 0.0,      # every actuator (a list: one per actuator)
    'rack_travel': [0.030, 0.030, 0.030, 0.030],
    'rack_speed_limit': [0.001, 0.001, 0.001, 0.001],
}

_SEGMENT_FIELDS = ('segment_lengths', 'segment_offsets', 'pitch_radii', 'bend_limits', 'bend_carryover')
_ACTUATOR_FIELDS = (
    'actuator_segments', 'actuator_angles', 'actuator_directions',
    'transmission_gains', 'backlash', 'rack_travel', 'rack_speed_limit', 'pretension_stretch',
)


def default() -> RobotDescription:
    """The two-segment, four-rack catheter of docs/design.md."""
    return from_dict(DEFAULTS)


def from_dict(values: Mapping[str, Any]) -> RobotDescription:
    """Build a description from parameter-style lists (keys of ``DEFAULTS``).

    Missing keys take the default. Per-actuator fields may be a single number,
    which applies to every actuator. Raises ``ValueError`` naming the field on
    any bad value.
    """
    unknown = set(values) - set(DEFAULTS)
    if unknown:
        raise ValueError(f'unknown robot field(s): {", ".join(sorted(unknown))}')
    merged = {**DEFAULTS, **values}

    names = merged['actuator_names']
    if isinstance(names, str) or not isinstance(names, Sequence):
        raise ValueError('actuator_names: expected a list of names')
    n_act = len(names)
    lengths = _float_list(merged, 'segment_lengths')
    n_seg = len(lengths)
    seg = {f: _float_list(merged, f, n_seg) for f in _SEGMENT_FIELDS}
    act = {f: _float_list(merged, f, n_act) for f in _ACTUATOR_FIELDS}

    segments = tuple(
        Segment(f'segment_{i + 1}', seg['segment_lengths'][i], seg['segment_offsets'][i],
                seg['pitch_radii'][i], seg['bend_limits'][i], seg['bend_carryover'][i])
        for i in range(n_seg))
    actuators = []
    for i, name in enumerate(names):
        seg_number = act['actuator_segments'][i]
        direction = act['actuator_directions'][i]
        if seg_number != int(seg_number):
            raise ValueError(f'actuator_segments[{i}]: {seg_number} is not a segment number')
        if direction != int(direction):
            raise ValueError(f'actuator_directions[{i}]: {direction} is not +1 or -1')
        actuators.append(Actuator(
            str(name), int(seg_number) - 1, act['actuator_angles'][i], int(direction),
            act['transmission_gains'][i], act['backlash'][i], act['rack_travel'][i],
            act['rack_speed_limit'][i], act['pretension_stretch'][i]))
    return RobotDescription(segments, tuple(actuators))


def ideal_transmission(robot: RobotDescription) -> RobotDescription:
    """The same geometry with an ideal transmission: gains 1, no carryover, backlash or pretension stretch.

    What the racks do to the tendons of a catheter, before its tendons
    stretch: the simulator's physical catheter is driven by this, whatever
    transmission the kinematics were calibrated to.
    """
    return RobotDescription(
        tuple(replace(s, carryover=0.0) for s in robot.segments),
        tuple(replace(a, gain=1.0, backlash=0.0, pretension_stretch=0.0) for a in robot.actuators))


def to_dict(robot: RobotDescription) -> dict[str, Any]:
    """A description as the parameter-style dict ``from_dict`` takes (its inverse)."""
    return {
        'segment_lengths': [s.length for s in robot.segments],
        'segment_offsets': [s.offset for s in robot.segments],
        'pitch_radii': [s.pitch_radius for s in robot.segments],
        'bend_limits': [s.max_bend for s in robot.segments],
        'bend_carryover': [s.carryover for s in robot.segments],
        'actuator_names': list(robot.actuator_names),
        'actuator_segments': [a.segment + 1 for a in robot.actuators],
        'actuator_angles': [a.angle for a in robot.actuators],
        'actuator_directions': [a.direction for a in robot.actuators],
        'transmission_gains': [a.gain for a in robot.actuators],
        'backlash': [a.backlash for a in robot.actuators],
        'pretension_stretch': [a.pretension_stretch for a in robot.actuators],
        'rack_travel': [a.travel for a in robot.actuators],
        'rack_speed_limit': [a.max_speed for a in robot.actuators],
    }


def _float_list(values: Mapping[str, Any], field: str, length: int | None = None) -> list[float]:
    raw = values[field]
    if isinstance(raw, (int, float)) and not isinstance(raw, bool) and length is not None:
        raw = [raw] * length
    try:
        out = [float(x) for x in raw]
    except (TypeError, ValueError):
        raise ValueError(f'{field}: expected a list of numbers, got {raw!r}') from None
    if length is not None and len(out) != length:
        kind = 'segment' if field in _SEGMENT_FIELDS else 'actuator'
        raise ValueError(f'{field}: {len(out)} values for {length} {kind}s')
    for i, x in enumerate(out):
        if not math.isfinite(x):
            raise ValueError(f'{field}[{i}]: {x} is not finite')
    return out


def _validate(robot: RobotDescription) -> None:
    if not robot.segments:
        raise ValueError('segment_lengths: at least one segment is needed')
    for i, s in enumerate(robot.segments):
        _check(s.length > 0, f'segment_lengths[{i}]: {s.length} m must be > 0')
        _check(math.isfinite(s.offset), f'segment_offsets[{i}]: must be finite')
        _check(s.pitch_radius > 0, f'pitch_radii[{i}]: {s.pitch_radius} m must be > 0')
        _check(0 < s.max_bend < math.pi,
               f'bend_limits[{i}]: {s.max_bend} rad must be in (0, pi)')
        _check(0 <= s.carryover < 1, f'bend_carryover[{i}]: {s.carryover} must be in [0, 1)')
    _check(robot.segments[-1].carryover == 0,
           f'bend_carryover[{len(robot.segments) - 1}]: the distal segment carries no bend over, must be 0')
    names = robot.actuator_names
    _check(len(set(names)) == len(names), f'actuator_names: duplicate names in {list(names)}')
    for i, a in enumerate(robot.actuators):
        _check(bool(a.name.strip()), f'actuator_names[{i}]: empty name')
        _check(0 <= a.segment < robot.n_segments,
               f'actuator_segments[{i}]: {a.segment + 1} is not in 1..{robot.n_segments}')
        _check(a.direction in (1, -1), f'actuator_directions[{i}]: {a.direction} is not +1 or -1')
        _check(math.isfinite(a.angle), f'actuator_angles[{i}]: must be finite')
        _check(a.gain > 0, f'transmission_gains[{i}]: {a.gain} must be > 0')
        _check(a.travel > 0, f'rack_travel[{i}]: {a.travel} m must be > 0')
        _check(0 <= a.backlash < a.travel,
               f'backlash[{i}]: {a.backlash} m must be in [0, rack_travel)')
        _check(a.max_speed > 0, f'rack_speed_limit[{i}]: {a.max_speed} m/s must be > 0')
        _check(0 <= a.pretension_stretch < a.travel,
               f'pretension_stretch[{i}]: {a.pretension_stretch} m must be in [0, rack_travel)')
    # Each segment's two bending DOF must be steerable by its own tendons: the
    # pairs ending there need two independent directions (0 and 90 deg, not 0
    # and 180).
    for k, s in enumerate(robot.segments):
        angles = [a.angle for a in robot.actuators if a.segment == k]
        directions = np.array([[math.cos(p), math.sin(p)] for p in angles]).reshape(-1, 2)
        _check(np.linalg.matrix_rank(directions, tol=1e-6) == 2,
               f'actuator_angles: {s.name} needs two tendon pairs at independent '
               f'angles, has {len(angles)}')


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)

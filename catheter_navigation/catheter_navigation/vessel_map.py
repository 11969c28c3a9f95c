"""Task scenes from the paper's experiments, as data a lab can edit (YAML).

A scene lives in ``catheter_base`` (z along the straight catheter, which the
insertion stage advances; x and y as segment 1's bending axes u and v) and
holds:

- ``rings``: discs the tip must pass through (the ring course),
- ``vessels``: straight tubes drawn for context (the aorta),
- ``branches``: side vessels leaving a vessel at a take-off angle; those
  with ``target: true`` are to be entered by the tip;
- ``access``: the branch the catheter comes up (an iliac artery), or none:
  on the physics backend the passive shaft is then pushed up its axis and
  bends into the parent vessel; without one the catheter comes straight
  along ``catheter_base`` +z.

A branch's ``take_off_angle`` is the angle between its axis and the axis of
its parent vessel, measured from the direction the catheter advances in
(``end - start`` of the parent): the turn the tip must make to enter it.
``azimuth`` is the direction around the parent, measured about its axis from
``catheter_base`` +x (+y for a parent along x). No rclpy here.
"""

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from catheter_common.config_files import config_file

SCENE_FILE_PREFIX = 'scene_'


@dataclass(frozen=True)
class Ring:
    name: str
    center: np.ndarray        # m, catheter_base
    normal: np.ndarray        # unit; the direction of passage
    inner_radius: float       # m: the opening the tip must pass through
    outer_radius: float       # m: for drawing


@dataclass(frozen=True)
class Vessel:
    name: str
    start: np.ndarray         # m, catheter_base
    end: np.ndarray           # m
    radius: float             # m, lumen

    @property
    def axis(self):
        d = self.end - self.start
        return d / np.linalg.norm(d)


@dataclass(frozen=True)
class Branch:
    name: str
    parent: str
    origin: np.ndarray        # m: where the branch axis leaves the parent's axis
    direction: np.ndarray     # unit axis, pointing away from the parent
    radius: float             # m, lumen
    length: float             # m, from the ostium
    ostium: float             # m along the axis from origin to the parent's wall
    take_off_angle: float     # rad
    target: bool

    def point(self, s):
        """The point at distance ``s`` (m) along the axis from the origin."""
        return self.origin + s * self.direction


@dataclass(frozen=True)
class Scene:
    name: str
    description: str
    rings: tuple
    vessels: tuple
    branches: tuple
    heading_tolerance: float  # rad: tip heading vs branch axis to count as entered
    insertion_limits: tuple   # (min, max) m of the insertion stage the scene needs
    access: str = ''          # the branch the catheter comes up ('' for none: straight along +z)

    @property
    def targets(self):
        """Names of what must be reached: every ring, then every target branch."""
        return [r.name for r in self.rings] + [b.name for b in self.branches if b.target]


def _vector(values, field):
    try:
        v = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{field}: expected 3 numbers, got {values!r}') from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f'{field}: expected 3 finite numbers, got {values!r}')
    return v


def _number(entry, key, field, low=None, high=None, default=None):
    value = entry.get(key, default)
    if value is None:
        raise ValueError(f'{field}.{key}: missing')
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f'{field}.{key}: expected a number, got {value!r}')
    if (low is not None and value <= low) or (high is not None and value >= high):
        raise ValueError(f'{field}.{key}: {value} is outside ({low}, {high})')
    return float(value)


def perpendicular_basis(axis):
    """Two unit vectors that make a right-handed frame with the unit ``axis``."""
    reference = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = reference - np.dot(reference, axis) * axis
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def _known(entry, allowed, field):
    if not isinstance(entry, dict):
        raise ValueError(f'{field}: expected a mapping, got {entry!r}')
    unknown = set(entry) - set(allowed)
    if unknown:
        raise ValueError(f'{field}: unknown key(s) {sorted(unknown)}')


def scene_from_dict(data):
    """Build a validated Scene; a ValueError names the bad field."""
    _known(data, {'name', 'description', 'rings', 'vessels', 'branches',
                  'heading_tolerance_deg', 'insertion_limits', 'access'}, 'scene')
    name = data.get('name')
    if not isinstance(name, str) or not name:
        raise ValueError('name: expected a non-empty string')
    rings = []
    for i, entry in enumerate(data.get('rings') or []):
        field = f'rings[{i}]'
        _known(entry, {'name', 'center', 'normal', 'inner_radius', 'outer_radius'}, field)
        normal = _vector(entry.get('normal', [0, 0, 1]), f'{field}.normal')
        if np.linalg.norm(normal) == 0:
            raise ValueError(f'{field}.normal: must not be zero')
        inner = _number(entry, 'inner_radius', field, low=0.0)
        rings.append(Ring(str(entry.get('name', f'ring_{i + 1}')), _vector(entry.get('center'), f'{field}.center'),
                          normal / np.linalg.norm(normal), inner,
                          _number(entry, 'outer_radius', field, low=0.0, default=inner * 1.3)))
    vessels = {}
    for i, entry in enumerate(data.get('vessels') or []):
        field = f'vessels[{i}]'
        _known(entry, {'name', 'start', 'end', 'radius'}, field)
        vessel = Vessel(str(entry.get('name', f'vessel_{i + 1}')), _vector(entry.get('start'), f'{field}.start'),
                        _vector(entry.get('end'), f'{field}.end'), _number(entry, 'radius', field, low=0.0))
        if np.linalg.norm(vessel.end - vessel.start) == 0:
            raise ValueError(f'{field}: start and end coincide')
        vessels[vessel.name] = vessel
    branches = []
    for i, entry in enumerate(data.get('branches') or []):
        field = f'branches[{i}]'
        _known(entry, {'name', 'parent', 'height', 'azimuth_deg', 'take_off_angle_deg', 'radius',
                       'length', 'target'}, field)
        parent = vessels.get(entry.get('parent'))
        if parent is None:
            raise ValueError(f'{field}.parent: {entry.get("parent")!r} is not one of the vessels {sorted(vessels)}')
        angle = math.radians(_number(entry, 'take_off_angle_deg', field, low=0.0, high=180.0))
        azimuth = math.radians(_number(entry, 'azimuth_deg', field, default=0.0))
        e1, e2 = perpendicular_basis(parent.axis)
        direction = (math.cos(angle) * parent.axis
                     + math.sin(angle) * (math.cos(azimuth) * e1 + math.sin(azimuth) * e2))
        height = _number(entry, 'height', field)
        radius = _number(entry, 'radius', field, low=0.0)
        branches.append(Branch(
            str(entry.get('name', f'branch_{i + 1}')), parent.name, parent.start + height * parent.axis,
            direction, radius, _number(entry, 'length', field, low=0.0),
            parent.radius / math.sin(angle), angle, bool(entry.get('target', True))))
    names = [r.name for r in rings] + list(vessels) + [b.name for b in branches]
    if len(set(names)) != len(names):
        raise ValueError(f'names must be distinct, got {names}')
    tolerance = math.radians(_number(data, 'heading_tolerance_deg', 'scene', low=0.0, high=90.0, default=20.0))
    limits = data.get('insertion_limits', [0.0, 0.0])
    if (not isinstance(limits, (list, tuple)) or len(limits) != 2
            or not all(isinstance(x, (int, float)) for x in limits) or limits[0] > limits[1]):
        raise ValueError(f'insertion_limits: expected [min, max] in m, got {limits!r}')
    access = data.get('access') or ''
    if access and access not in [b.name for b in branches if not b.target]:
        raise ValueError(f'access: {access!r} is not one of the branches that are not targets '
                         f'{[b.name for b in branches if not b.target]}')
    return Scene(name, str(data.get('description', '')), tuple(rings), tuple(vessels.values()),
                 tuple(branches), tolerance, (float(limits[0]), float(limits[1])), access)


def load_yaml_file(path, what, build):
    """``build(data)`` of the YAML file at ``path``; a ValueError names the file (``what``) and the field."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f'{what} file {path} does not exist') from None
    except yaml.YAMLError as exc:
        raise ValueError(f'{what} file {path}: {exc}') from None
    try:
        return build(data or {})
    except ValueError as exc:
        raise ValueError(f'{what} file {path}: {exc}') from None


def scene_path(name_or_path):
    """A scene file: a path, or the name of a bundled scene (``aorta``, ``rings``)."""
    path = Path(name_or_path)
    if path.suffix in ('.yaml', '.yml'):
        return path
    return config_file('catheter_navigation', f'{SCENE_FILE_PREFIX}{name_or_path}.yaml')


def load_scene(name_or_path):
    return load_yaml_file(scene_path(name_or_path), 'scene', scene_from_dict)

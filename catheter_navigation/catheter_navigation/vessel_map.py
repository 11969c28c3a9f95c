"""Task scenes, as data a lab can edit (YAML): rings, vessels as centrelines, grafts; no rclpy.

A scene file is written in its own frame, right-handed and named for the
patient (LPS): x to the patient's left, y posterior, z cranial, metres; for
an access from the groin that frame is ``catheter_base`` (the stage at the
iliac bifurcation pointing cranially). It holds:

- ``rings``: discs the tip must pass through (the ring course);
- ``vessels``: lumens given as a centreline ``[[x, y, z, r], ...]`` (a
  point and the lumen's radius there, listed from the vessel's distal end
  to its proximal end: the aorta from its bifurcation up), or straight as
  ``start``, ``end``, ``radius`` (a two-point centreline);
- ``branches``: side vessels of a vessel, given as a centreline from
  inside the parent's lumen outwards (the ostium is where it leaves the
  parent's lumen; its angles are measured from the curve), or declared
  straight by ``height`` (arc length of its origin along the parent's
  centreline), ``azimuth_deg`` (about the parent's tangent from +x; +y for
  a parent along x), ``distal_angle_deg``, ``radius`` and ``length`` (m past
  the ostium). Those with ``target: true`` are to be entered by the tip;
- ``grafts``: main-body stent grafts, thin-walled tubes along their own
  centreline, with ``fenestrations`` (a target branch and a diameter) where
  that branch's centreline crosses the graft's wall;
- ``access``: the way the catheter comes in, or a list of the ways the
  scene allows (the first the default): a branch's name (not a target):
  up that branch from its far end (the groin, an iliac artery); a vessel's
  name: down that vessel from its proximal end (from above: a brachial or
  axillary access through the descending thoracic aorta). An entry may be
  a mapping ``{vessel: name, insertion_limits: [min, max]}``. Without one
  the catheter comes straight along ``catheter_base`` +z.

Angles are the anatomists': a branch's ``distal_angle`` is between its
first 10 mm past the ostium and its parent *distal* to the ostium (the
caudal aorta for a visceral branch). The turn the tip must make depends on
the access: from the groin the catheter advances against the parent's
distal direction (turn = 180 deg - distal angle), from above along it
(turn = distal angle). The old ``take_off_angle_deg``, measured from the
other side, is refused so that no file is silently flipped.

A Scene is built for one access and expressed in that access's
``catheter_base`` (the kinematic model's base is always the stage): for an
access from above the file's geometry is turned so that the stage sits at
the access vessel's proximal end with +z down its proximal tangent and +x
towards the file's +x.
"""

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from catheter_common.config_files import config_file
from catheter_navigation.centreline import Centreline

SCENE_FILE_PREFIX = 'scene_'


@dataclass(frozen=True)
class Ring:
    name: str
    center: np.ndarray        # m, catheter_base
    normal: np.ndarray        # unit; the direction of passage
    inner_radius: float       # m: the opening the tip must pass through
    outer_radius: float       # m: for drawing


BRANCH_DIRECTION_RUN = 0.010   # m past the ostium: a branch's direction is its chord over them, as anatomists measure
OSTIUM_STEP = 0.0005           # m: the search for where a centreline leaves a lumen steps this far, then bisects


@dataclass(frozen=True, eq=False)
class Vessel:
    name: str
    centreline: Centreline    # m, catheter_base; from the distal end to the proximal end

    @property
    def start(self):
        return self.centreline.points[0]

    @property
    def end(self):
        return self.centreline.points[-1]

    @property
    def radius(self):
        """The lumen's largest radius (m)."""
        return float(np.max(self.centreline.radii))

    @property
    def axis(self):
        """The unit chord from start to end (a straight vessel's axis; a curved one: ``centreline.tangent_at``)."""
        d = self.end - self.start
        return d / np.linalg.norm(d)


@dataclass(frozen=True, eq=False)
class Branch:
    name: str
    parent: str
    centreline: Centreline    # m, catheter_base; from inside the parent's lumen outwards
    ostium: float             # m along the centreline where it leaves the parent's lumen
    direction: np.ndarray     # unit: the chord of its first BRANCH_DIRECTION_RUN past the ostium
    distal_angle: float       # rad between ``direction`` and the parent's distal tangent at the ostium
    turn: float               # rad the tip must turn into it from the scene's access
    target: bool

    @property
    def origin(self):
        return self.centreline.points[0]

    @property
    def radius(self):
        """The lumen's radius (m) at the ostium."""
        return float(self.centreline.radius_at(self.ostium))

    @property
    def length(self):
        """m of the branch modelled past its ostium."""
        return self.centreline.length - self.ostium

    def point(self, s):
        """The centreline's point at arc length ``s`` (m) from the origin."""
        return self.centreline.at(s)


@dataclass(frozen=True, eq=False)
class Fenestration:
    target: str               # the branch it opens onto
    radius: float             # m
    centre: np.ndarray        # m: where the target's centreline crosses the graft's wall
    normal: np.ndarray        # unit: the target's tangent there


@dataclass(frozen=True, eq=False)
class Graft:
    name: str
    centreline: Centreline    # m: the graft's lumen
    fenestrations: tuple


@dataclass(frozen=True)
class Access:
    name: str                 # the access vessel's (or branch's) name
    from_above: bool          # down a vessel from its proximal end; else up a branch from its far end
    insertion_limits: tuple   # (min, max) m of the stage on this access


@dataclass(frozen=True, eq=False)
class Scene:
    name: str
    description: str
    rings: tuple
    vessels: tuple
    branches: tuple
    heading_tolerance: float  # rad: tip heading vs branch axis to count as entered
    insertion_limits: tuple   # (min, max) m of the insertion stage on this scene's access
    access: str = ''          # the access vessel ('' for none: straight along +z)
    grafts: tuple = ()
    accesses: tuple = ()      # every Access the file allows
    access_from_above: bool = False
    to_file_frame: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(4))  # catheter_base -> the file's frame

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


def _angle(a, b):
    return math.acos(float(np.clip(np.dot(a, b), -1.0, 1.0)))


def leaving_arc(line, inside, field, what):
    """The arc length (m) along ``line`` where it first leaves the lumen ``inside`` (a Centreline, its ends
    open): ``line`` must start inside it and leave it; a ValueError names ``field`` and ``what``."""
    depth = inside.signed_distances(line.at(0.0))[0]
    if depth >= 0.0:
        raise ValueError(f'{field}[0]: starts {1e3 * depth:.1f} mm outside {what}: '
                         f'the centreline must start inside it')
    steps = np.arange(0.0, line.length + OSTIUM_STEP, OSTIUM_STEP)
    steps[-1] = min(steps[-1], line.length)
    outside = np.nonzero(inside.signed_distances(line.at(steps)) > 0.0)[0]
    if not len(outside):
        raise ValueError(f'{field}: never leaves {what} ({1e3 * line.length:.0f} mm of centreline)')
    low, high = steps[outside[0] - 1], steps[outside[0]]
    for _ in range(30):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if inside.signed_distances(line.at(middle))[0] <= 0.0 else (low, middle)
    return float(high)


def _vessel(i, entry):
    field = f'vessels[{i}]'
    _known(entry, {'name', 'start', 'end', 'radius', 'centreline'}, field)
    name = str(entry.get('name', f'vessel_{i + 1}'))
    field = f'{field} ({name})'
    if 'centreline' in entry:
        if {'start', 'end', 'radius'} & set(entry):
            raise ValueError(f'{field}: give either a centreline or start, end and radius')
        return Vessel(name, Centreline.build(entry['centreline'], f'{field}.centreline'))
    start, end = _vector(entry.get('start'), f'{field}.start'), _vector(entry.get('end'), f'{field}.end')
    if np.linalg.norm(end - start) == 0:
        raise ValueError(f'{field}: start and end coincide')
    radius = _number(entry, 'radius', field, low=0.0)
    return Vessel(name, Centreline(np.array([start, end]), np.array([radius, radius])))


OLD_ANGLE_FIELD = 'take_off_angle_deg'


def _branch(i, entry, vessels, from_above):
    field = f'branches[{i}]'
    _known(entry, {'name', 'parent', 'height', 'azimuth_deg', 'distal_angle_deg', 'radius', 'length', 'target',
                   'centreline', OLD_ANGLE_FIELD}, field)
    name = str(entry.get('name', f'branch_{i + 1}'))
    field = f'{field} ({name})'
    if OLD_ANGLE_FIELD in entry:
        raise ValueError(
            f'{field}.{OLD_ANGLE_FIELD}: no longer read. It was measured from the parent above the ostium '
            f'(the way the catheter advanced); a branch now gives distal_angle_deg, the anatomists\' angle from '
            f'the parent distal to the ostium (the caudal aorta): distal_angle_deg = 180 - {OLD_ANGLE_FIELD}')
    parent = vessels.get(entry.get('parent'))
    if parent is None:
        raise ValueError(f'{field}.parent: {entry.get("parent")!r} is not one of the vessels {sorted(vessels)}')
    lumen = parent.centreline.extended()
    what = f"its parent's ({parent.name}) lumen"
    if 'centreline' in entry:
        declared = {'height', 'azimuth_deg', 'distal_angle_deg', 'radius', 'length'} & set(entry)
        if declared:
            raise ValueError(f'{field}: give either a centreline or {sorted(declared)}, not both')
        line = Centreline.build(entry['centreline'], f'{field}.centreline')
        ostium = leaving_arc(line, lumen, f'{field}.centreline', what)
    else:
        distal = math.radians(_number(entry, 'distal_angle_deg', field, low=0.0, high=180.0))
        azimuth = math.radians(_number(entry, 'azimuth_deg', field, default=0.0))
        height = _number(entry, 'height', field)
        radius = _number(entry, 'radius', field, low=0.0)
        length = _number(entry, 'length', field, low=0.0)
        origin = parent.centreline.at(height)
        up = parent.centreline.tangent_at(height)
        e1, e2 = perpendicular_basis(up)
        away = math.pi - distal   # from the parent's proximal direction
        direction = math.cos(away) * up + math.sin(away) * (math.cos(azimuth) * e1 + math.sin(azimuth) * e2)
        reach = 10.0 * parent.radius + length
        probe = Centreline(np.array([origin, origin + reach * direction]), np.array([radius, radius]))
        ostium = leaving_arc(probe, lumen, field, what)
        line = Centreline(np.array([origin, origin + (ostium + length) * direction]), np.array([radius, radius]))
    run = min(line.length, ostium + BRANCH_DIRECTION_RUN)
    if run - ostium <= 0.0:
        raise ValueError(f'{field}: ends at its ostium')
    direction = line.chord(ostium, run)
    foot, _ = parent.centreline.project(line.at(ostium))
    distal_tangent = -parent.centreline.tangent_at(foot[0])
    distal_angle = _angle(direction, distal_tangent)
    turn = distal_angle if from_above else math.pi - distal_angle
    return Branch(name, parent.name, line, ostium, direction, distal_angle, turn,
                  bool(entry.get('target', True)))


def _graft(i, entry, branches):
    field = f'grafts[{i}]'
    _known(entry, {'name', 'centreline', 'fenestrations'}, field)
    name = str(entry.get('name', f'graft_{i + 1}'))
    field = f'{field} ({name})'
    line = Centreline.build(entry.get('centreline'), f'{field}.centreline')
    fenestrations = []
    for j, hole in enumerate(entry.get('fenestrations') or []):
        where = f'{field}.fenestrations[{j}]'
        _known(hole, {'target', 'diameter'}, where)
        branch = branches.get(hole.get('target'))
        if branch is None:
            raise ValueError(f'{where}.target: {hole.get("target")!r} is not one of the branches {sorted(branches)}')
        diameter = _number(hole, 'diameter', where, low=0.0, high=2.0 * float(np.min(line.radii)))
        s = leaving_arc(branch.centreline, line.extended(), f'{where} ({branch.name})', f'the graft {name}')
        fenestrations.append(Fenestration(branch.name, diameter / 2.0, branch.point(s),
                                          branch.centreline.tangent_at(s)))
    return Graft(name, line, tuple(fenestrations))


def _limits(value, field):
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value)
            or value[0] > value[1]):
        raise ValueError(f'{field}: expected [min, max] in m, got {value!r}')
    return float(value[0]), float(value[1])


def _accesses(data, vessel_names, groin_names, limits):
    raw = data.get('access') or []
    raw = [raw] if isinstance(raw, (str, dict)) else raw
    if not isinstance(raw, (list, tuple)):
        raise ValueError(f'access: expected a name or a list of them, got {raw!r}')
    found = []
    for i, entry in enumerate(raw):
        field = f'access[{i}]' if len(raw) > 1 else 'access'
        own = limits
        if isinstance(entry, dict):
            _known(entry, {'vessel', 'insertion_limits'}, field)
            if 'insertion_limits' in entry:
                own = _limits(entry['insertion_limits'], f'{field}.insertion_limits')
            entry = entry.get('vessel')
        if entry in groin_names:
            found.append(Access(entry, False, own))
        elif entry in vessel_names:
            found.append(Access(entry, True, own))
        else:
            raise ValueError(f'{field}: {entry!r} is neither a branch that is not a target {sorted(groin_names)} '
                             f'(up it from the groin) nor a vessel {sorted(vessel_names)} (down it from above)')
    if len({a.name for a in found}) != len(found):
        raise ValueError(f'access: names an access twice: {[a.name for a in found]}')
    return tuple(found)


def _from_above_frame(vessel):
    """4x4 catheter_base -> file frame for a stage at ``vessel``'s proximal end pointing down it."""
    line = vessel.centreline
    z = -line.tangent_at(line.length)
    x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    if np.linalg.norm(x) < 1e-6:
        raise ValueError(f'access: {vessel.name} runs along x at its proximal end; no frame from above')
    x /= np.linalg.norm(x)
    frame = np.eye(4)
    frame[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    frame[:3, 3] = line.points[-1]
    return frame


def _moved(scene, frame):
    """``scene`` with every point and direction taken from the file's frame into catheter_base, where
    ``frame`` is catheter_base -> file."""
    rotation, origin = frame[:3, :3].T, frame[:3, 3]

    def point(p):
        return (np.asarray(p) - origin) @ rotation.T

    def direction(d):
        return np.asarray(d) @ rotation.T

    def line(c):
        return Centreline(point(c.points), c.radii)

    return dataclasses.replace(
        scene,
        rings=tuple(dataclasses.replace(r, center=point(r.center), normal=direction(r.normal)) for r in scene.rings),
        vessels=tuple(dataclasses.replace(v, centreline=line(v.centreline)) for v in scene.vessels),
        branches=tuple(dataclasses.replace(b, centreline=line(b.centreline), direction=direction(b.direction))
                       for b in scene.branches),
        grafts=tuple(dataclasses.replace(g, centreline=line(g.centreline), fenestrations=tuple(
            dataclasses.replace(f, centre=point(f.centre), normal=direction(f.normal)) for f in g.fenestrations))
            for g in scene.grafts),
        to_file_frame=frame)


def scene_from_dict(data, access=None):
    """Build a validated Scene for ``access`` (a name the file allows; None: its first); a ValueError names
    the bad field."""
    _known(data, {'name', 'description', 'rings', 'vessels', 'branches', 'grafts',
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
        vessel = _vessel(i, entry)
        vessels[vessel.name] = vessel
    limits = _limits(data.get('insertion_limits', [0.0, 0.0]), 'insertion_limits')
    raw_branches = data.get('branches') or []
    groin = {str(b.get('name')) for b in raw_branches if isinstance(b, dict) and b.get('target') is False}
    accesses = _accesses(data, set(vessels), groin, limits)
    chosen = None
    if accesses:
        by_name = {a.name: a for a in accesses}
        if access is not None and access not in by_name:
            raise ValueError(f'access: {access!r} is not one of the accesses the scene allows {sorted(by_name)}')
        chosen = by_name[access] if access is not None else accesses[0]
    elif access:
        raise ValueError(f'access: {access!r}: the scene allows no access')
    from_above = chosen is not None and chosen.from_above
    branches = {}
    for i, entry in enumerate(raw_branches):
        branch = _branch(i, entry, vessels, from_above)
        branches[branch.name] = branch
    grafts = [_graft(i, entry, branches) for i, entry in enumerate(data.get('grafts') or [])]
    names = [r.name for r in rings] + list(vessels) + list(branches) + [g.name for g in grafts]
    if len(set(names)) != len(names) or len(names) != len(rings) + len(data.get('vessels') or []) + len(
            raw_branches) + len(grafts):
        raise ValueError(f'names must be distinct, got {names}')
    tolerance = math.radians(_number(data, 'heading_tolerance_deg', 'scene', low=0.0, high=90.0, default=20.0))
    scene = Scene(name, str(data.get('description', '')), tuple(rings), tuple(vessels.values()),
                  tuple(branches.values()), tolerance, chosen.insertion_limits if chosen else limits,
                  chosen.name if chosen else '', tuple(grafts), accesses, from_above)
    return _moved(scene, _from_above_frame(vessels[chosen.name])) if from_above else scene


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


# bundled scenes' old names: the bench phantom was called aorta before it said what it is
SCENE_ALIASES = {'aorta': 'cranial_phantom'}


def scene_path(name_or_path):
    """A scene file: a path, or the name of a bundled scene (``cranial_phantom``, ``aaa``, ``aaa_fevar``,
    ``rings``; ``aorta`` is the phantom's old name)."""
    path = Path(name_or_path)
    if path.suffix in ('.yaml', '.yml'):
        return path
    name = SCENE_ALIASES.get(str(name_or_path), name_or_path)
    return config_file('catheter_navigation', f'{SCENE_FILE_PREFIX}{name}.yaml')


def load_scene(name_or_path, access=None):
    """The scene file ``name_or_path`` (see :func:`scene_path`) for ``access`` (None: the file's first)."""
    return load_yaml_file(scene_path(name_or_path), 'scene', lambda data: scene_from_dict(data, access))

"""A lab's CT segmentation as a scene file: centrelines from 3D Slicer, VMTK or a CSV, registered to catheter_base.

The logic of the ``import_scene`` entry point (``import_scene.py``), no rclpy:

1. **Read** the centrelines with their radii, each as a :class:`SourceCurve` in the file's own coordinates
   and units: VMTK's ``.vtp`` (one polyline per line cell, the radius in the point array
   ``MaximumInscribedSphereRadius``), 3D Slicer's markups curves ``.mrk.json`` (the ``Radius`` measurement
   SlicerVMTK's Extract Centerline writes) and plain ``x, y, z, r`` CSV files (one vessel each).
2. **Bring them into one source frame**, right-handed LPS in metres: ``--mirror-x`` negates the file's x
   first (a mirrored export), a RAS file has its x and y negated (RAS -> LPS is a half turn about z, no
   mirror), and the units are scaled to m (Slicer and VMTK write mm).
3. **Register** that frame to ``catheter_base`` (right-handed LPS: x to the patient's left, y posterior, z
   cranial) by a rigid 4x4 matrix or by three landmarks (:func:`registration_from_landmarks`).
4. **Name** the curves (vessel, or branch of a parent), orient each (a vessel caudal to cranial; a branch from
   inside its parent's lumen outwards), trim a branch's copy of its parent's trunk (VMTK repeats the shared
   trunk in every source-to-target path), resample, and write the scene YAML with a comment block naming
   every vessel's source; :func:`catheter_navigation.vessel_map.scene_from_dict` validates it.

Every problem is a :class:`SceneImportError` (a ValueError) naming the file, the curve and the point.
"""

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from catheter_navigation.centreline import Centreline
from catheter_navigation.vessel_map import scene_from_dict

UNITS = {'um': 1e-6, 'mm': 1e-3, 'cm': 1e-2, 'm': 1.0}
SYSTEMS = ('LPS', 'RAS')
VMTK_RADIUS_ARRAY = 'MaximumInscribedSphereRadius'
SLICER_RADIUS_MEASUREMENT = 'Radius'
DEFAULT_SPACING = 0.002          # m between resampled points: the walls' staves need no finer
ROUNDING = 4                     # decimals of a metre written: 0.1 mm
AORTA_DIAMETER = (0.010, 0.040)  # m: a plausible adult abdominal aorta; outside it the units are likely wrong
FAR_FROM_ORIGIN = 0.5            # m: a vessel starting further from catheter_base's origin is a likely mm/m slip
# Rigidity of a matrix: its 3x3 part divided by the unit scale must be orthonormal within this.
RIGID_TOLERANCE = 1e-6
# A matrix's unit scale: 1 takes the source in m, 0.001 in mm (as VMTK and Slicer write it).
MATRIX_SCALES = {1.0: 'm', 1e-3: 'mm'}
LANDMARK_SEPARATION = 1e-3       # m: closer landmarks (or the left one this close to the aorta's line) are collinear
TRUNK_TOLERANCE = 0.1            # share of the parent's radius within which a branch still runs on its trunk
TRUNK_OVERLAP = 2                # points of the shared trunk a trimmed branch keeps before it diverges


class SceneImportError(ValueError):
    """Bad input; the message names the file, the curve and the point."""


# -- the sources --------------------------------------------------------------


@dataclass(frozen=True)
class SourceCurve:
    """One centreline as its file gives it."""
    file: str            # the file's name (no folder: it goes into the scene's comments)
    kind: str            # 'cell' (VMTK), 'curve' (Slicer), 'file' (CSV), 'joined' (several end to end)
    key: str             # the cell index, the curve's name (or its index without one), the file's name
    index: int           # the cell's or curve's position in its file (0 for a CSV)
    points: np.ndarray   # (N, 3) in the file's coordinates and units
    radii: np.ndarray    # (N,) the same units
    units: str           # one of UNITS
    system: str          # 'LPS' or 'RAS'

    @property
    def label(self):
        if self.kind == 'file':
            return self.file
        if self.kind == 'curve':
            return f'{self.file} curve {self.key!r}'
        if self.kind == 'joined':
            return f'{self.file} curves {self.key!r}'
        return f'{self.file} cell {self.key}'

    def names(self):
        """The keys a mapping may use for this curve: the key, the index, and both qualified by the file."""
        stem = self.file.split('.')[0]
        plain = {self.key, str(self.index)} if self.kind != 'file' else {self.file, stem}
        return plain | {f'{prefix}:{key}' for prefix in (self.file, stem) for key in plain if self.kind != 'file'}


def _checked_curve(file, kind, key, index, points, radii, units, system):
    """A SourceCurve; NaN, too few points and non-positive radii refused, naming the point."""
    curve = SourceCurve(file, kind, key, index, np.asarray(points, dtype=float).reshape(-1, 3),
                        np.asarray(radii, dtype=float).reshape(-1), units, system)
    if len(curve.points) < 2:
        raise SceneImportError(f'{curve.label}: {len(curve.points)} point(s); a centreline needs at least two')
    if len(curve.radii) != len(curve.points):
        raise SceneImportError(f'{curve.label}: {len(curve.radii)} radii for {len(curve.points)} points')
    for i, (point, radius) in enumerate(zip(curve.points, curve.radii)):
        if not (np.all(np.isfinite(point)) and math.isfinite(radius)):
            raise SceneImportError(f'{curve.label}: point {i} is not finite: {list(point)}, radius {radius}')
        if radius <= 0.0:
            raise SceneImportError(f'{curve.label}: point {i}: radius {radius} {units} is not positive')
    return curve


def read_vtp(path, radius_array=VMTK_RADIUS_ARRAY, units='mm', system='LPS'):
    """VMTK centerlines (VTK XML PolyData): one SourceCurve per line or polyline cell, keyed by cell index."""
    from vtkmodules.vtkCommonCore import vtkObject
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader
    from vtkmodules.util.numpy_support import vtk_to_numpy

    path = Path(path)
    if not path.is_file():
        raise SceneImportError(f'{path.name}: no such file')
    reader = vtkXMLPolyDataReader()
    warnings = vtkObject.GetGlobalWarningDisplay()
    vtkObject.GlobalWarningDisplayOff()   # its own complaint would go to stderr unnamed; ours names the file
    try:
        if not reader.CanReadFile(str(path)):
            raise SceneImportError(f'{path.name}: not a VTK XML PolyData file')
        reader.SetFileName(str(path))
        reader.Update()
    finally:
        vtkObject.SetGlobalWarningDisplay(warnings)
    data = reader.GetOutput()
    if data is None or data.GetNumberOfPoints() == 0:
        raise SceneImportError(f'{path.name}: no points')
    arrays = data.GetPointData()
    radius = arrays.GetArray(radius_array)
    if radius is None:
        names = [arrays.GetArrayName(i) for i in range(arrays.GetNumberOfArrays())]
        raise SceneImportError(f'{path.name}: no point array {radius_array!r} (the radius; --radius-array NAME '
                               f'names another): the file has {names}')
    points = vtk_to_numpy(data.GetPoints().GetData()).astype(float)
    radii = vtk_to_numpy(radius).astype(float).reshape(len(points), -1)[:, 0]
    curves = []
    for cell in range(data.GetNumberOfCells()):
        if data.GetCellType(cell) not in (3, 4):   # VTK_LINE, VTK_POLY_LINE
            continue
        ids = data.GetCell(cell).GetPointIds()
        index = np.array([ids.GetId(k) for k in range(ids.GetNumberOfIds())], dtype=int)
        curves.append(_checked_curve(path.name, 'cell', str(cell), cell, points[index], radii[index],
                                     units, system))
    if not curves:
        raise SceneImportError(f'{path.name}: no line cells (VMTK writes one per centreline)')
    return curves


def read_markups(path):
    """3D Slicer markups curves (.mrk.json): one SourceCurve per ``Curve``, keyed by its name (or index)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise SceneImportError(f'{path.name}: no such file') from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SceneImportError(f'{path.name}: not JSON: {exc}') from None
    markups = data.get('markups') if isinstance(data, dict) else None
    if not isinstance(markups, list):
        raise SceneImportError(f'{path.name}: no "markups" list (a Slicer markups file has one)')
    curves = []
    for i, markup in enumerate(markups):
        if not isinstance(markup, dict) or markup.get('type') != 'Curve':
            continue
        name = str(markup.get('name') or i)
        label = f'{path.name} curve {name!r}'
        system = markup.get('coordinateSystem', 'LPS')
        if system not in SYSTEMS:
            raise SceneImportError(f'{label}: coordinateSystem {system!r} is not one of {list(SYSTEMS)}')
        units = markup.get('coordinateUnits', 'mm')
        if units not in ('mm', 'um'):
            raise SceneImportError(f'{label}: coordinateUnits {units!r} is not mm or um')
        points = []
        for k, point in enumerate(markup.get('controlPoints') or []):
            position = point.get('position') if isinstance(point, dict) else None
            if not (isinstance(position, list) and len(position) == 3):
                raise SceneImportError(f'{label}: controlPoints[{k}].position: expected [x, y, z], got {position!r}')
            points.append([float('nan') if v is None else v for v in position])
        radii = None
        for measurement in markup.get('measurements') or []:
            if isinstance(measurement, dict) and measurement.get('name') == SLICER_RADIUS_MEASUREMENT:
                radii = measurement.get('controlPointValues')
        if radii is None:
            raise SceneImportError(f'{label}: no measurement named {SLICER_RADIUS_MEASUREMENT!r} with '
                                   'controlPointValues (SlicerVMTK Extract Centerline writes it)')
        radii = [float('nan') if v is None else v for v in radii]
        curves.append(_checked_curve(path.name, 'curve', name, i, points, radii, units, system))
    if not curves:
        raise SceneImportError(f'{path.name}: no markup of type "Curve"')
    return curves


def read_csv(path, units='mm', system='LPS'):
    """One vessel as rows of x, y, z, r (commas or whitespace; a header row optional)."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except FileNotFoundError:
        raise SceneImportError(f'{path.name}: no such file') from None
    rows, header = [], False
    for number, line in enumerate(lines, start=1):
        fields = [f for f in re.split(r'[,;\s]+', line.strip()) if f]
        if not fields or fields[0].startswith('#'):
            continue
        try:
            values = [float(f) for f in fields]
        except ValueError:
            if not rows and not header:
                header = True   # a header row: x, y, z, r
                continue
            raise SceneImportError(f'{path.name} line {number}: expected x, y, z, r numbers, got {line!r}') from None
        if len(values) != 4:
            raise SceneImportError(f'{path.name} line {number}: expected 4 values x, y, z, r, got {len(values)}')
        rows.append(values)
    rows = np.array(rows, dtype=float).reshape(-1, 4)
    return [_checked_curve(path.name, 'file', path.name, 0, rows[:, :3], rows[:, 3], units, system)]


def read_sources(paths, radius_array=VMTK_RADIUS_ARRAY, units='mm', system='LPS'):
    """Every curve of the files, by their suffix (.vtp, .mrk.json / .json, .csv / .txt)."""
    curves = []
    for path in map(Path, paths):
        name = path.name.lower()
        if name.endswith('.vtp'):
            curves += read_vtp(path, radius_array, units, system)
        elif name.endswith('.json'):
            curves += read_markups(path)
        elif name.endswith(('.csv', '.txt')):
            curves += read_csv(path, units, system)
        else:
            raise SceneImportError(f'{path.name}: unknown kind of file (expected .vtp, .mrk.json or .csv)')
    return curves


def to_source_frame(points, system, units, mirror_x=False):
    """Points (N, 3) of a file into the source frame: right-handed LPS in m.

    ``mirror_x`` negates the file's x first (a left-handed export made right-handed); RAS -> LPS negates x
    and y (a half turn about z); then the units are scaled to m.
    """
    p = np.array(points, dtype=float).reshape(-1, 3)
    if mirror_x:
        p[:, 0] *= -1.0
    if system == 'RAS':
        p[:, :2] *= -1.0
    return p * UNITS[units]


# -- registration -------------------------------------------------------------


@dataclass(frozen=True)
class Registration:
    """The source frame (LPS, m) -> catheter_base (m), rigid."""
    rotation: np.ndarray       # 3x3, proper
    translation: np.ndarray    # (3,) m
    description: str           # for the scene's comments

    def apply(self, points):
        return np.asarray(points, dtype=float) @ self.rotation.T + self.translation

    @property
    def matrix(self):
        out = np.eye(4)
        out[:3, :3], out[:3, 3] = self.rotation, self.translation
        return out


MIRROR_HELP = ('a left-handed source (e.g. a frame that is LAS, or a mesh exported mirrored): '
               '--mirror-x flips the source\'s x first')


def read_matrix(path):
    """A 4x4 matrix from a .npy file or from text (16 numbers, whitespace or commas)."""
    path = Path(path)
    try:
        if path.suffix == '.npy':
            matrix = np.load(path, allow_pickle=False)
        else:
            fields = [f for f in re.split(r'[,;\s]+', path.read_text()) if f and not f.startswith('#')]
            matrix = np.array([float(f) for f in fields])
    except FileNotFoundError:
        raise SceneImportError(f'--matrix {path.name}: no such file') from None
    except ValueError as exc:
        raise SceneImportError(f'--matrix {path.name}: not 16 numbers: {exc}') from None
    matrix = np.asarray(matrix, dtype=float)
    if matrix.size != 16:
        raise SceneImportError(f'--matrix {path.name}: {matrix.size} numbers; a 4x4 matrix has 16')
    return matrix.reshape(4, 4)


def registration_from_matrix(matrix, name='--matrix'):
    """A rigid homogeneous matrix (source LPS in mm or m -> catheter_base m) as a Registration.

    Its 3x3 part is the rotation times the unit scale: 1 for a source in m, 0.001 for one in mm (VMTK's and
    Slicer's). Refused: a last row other than [0, 0, 0, 1], a negative determinant (it would mirror the
    anatomy), another scale, or a rotation part not orthonormal within RIGID_TOLERANCE.
    """
    matrix = np.asarray(matrix, dtype=float)
    if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
        raise SceneImportError(f'{name}: expected a finite 4x4 matrix')
    if not np.allclose(matrix[3], [0.0, 0.0, 0.0, 1.0], atol=RIGID_TOLERANCE, rtol=0.0):
        raise SceneImportError(f'{name}: the last row is {list(matrix[3])}, not [0, 0, 0, 1]')
    linear = matrix[:3, :3]
    determinant = float(np.linalg.det(linear))
    if determinant < 0.0:
        raise SceneImportError(f'{name}: the determinant is negative ({determinant:.6g}): it would mirror the '
                               f'anatomy; for {MIRROR_HELP}')
    scale = abs(determinant) ** (1.0 / 3.0)
    unit_scale = min(MATRIX_SCALES, key=lambda s: abs(math.log(max(scale, 1e-300) / s)))
    units = MATRIX_SCALES[unit_scale]
    rotation = linear / unit_scale
    deviation = float(np.max(np.abs(rotation.T @ rotation - np.eye(3))))
    if deviation > RIGID_TOLERANCE:
        scaled = abs(scale / unit_scale - 1.0) > RIGID_TOLERANCE
        raise SceneImportError(
            f'{name}: not rigid: ' + (f'it scales by {scale:.6g}, neither 1 (a source in m) nor 0.001 (in mm)'
                                      if scaled else
                                      f'its 3x3 part over the scale {unit_scale:g} is orthonormal only within '
                                      f'{deviation:.3g} (a shear or a stretch; within {RIGID_TOLERANCE:g} needed)'))
    return Registration(rotation, matrix[:3, 3].copy(), f'{name}: the source in {units}, rigid')


def parse_landmarks(text):
    """Three points from "x,y,z;x,y,z;x,y,z" (as a string)."""
    rows = [row for row in text.split(';') if row.strip()]
    try:
        points = np.array([[float(v) for v in re.split(r'[,\s]+', row.strip())] for row in rows])
    except ValueError:
        raise SceneImportError(f'--landmarks {text!r}: expected "x,y,z;x,y,z;x,y,z"') from None
    if points.shape != (3, 3):
        raise SceneImportError(f'--landmarks {text!r}: expected three points of three numbers')
    return points


def read_landmarks(path):
    """Three points from a file: a Slicer markups file (the first markup with three control points: its
    coordinateSystem and units come with it) or text rows of x, y, z. Returns (points, system or None, units or
    None)."""
    path = Path(path)
    if path.name.lower().endswith('.json'):
        try:
            data = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise SceneImportError(f'--landmarks {path.name}: not JSON: {exc}') from None
        for markup in (data.get('markups') or []) if isinstance(data, dict) else []:
            positions = [p.get('position') for p in markup.get('controlPoints') or [] if isinstance(p, dict)]
            if len(positions) == 3:
                return (np.array(positions, dtype=float), markup.get('coordinateSystem', 'LPS'),
                        markup.get('coordinateUnits', 'mm'))
        raise SceneImportError(f'--landmarks {path.name}: no markup with exactly three control points')
    rows = [line for line in path.read_text().splitlines()
            if line.strip() and not line.strip().startswith('#')]
    numeric = []
    for line in rows:
        try:
            numeric.append([float(v) for v in re.split(r'[,;\s]+', line.strip()) if v])
        except ValueError:
            if numeric:
                raise SceneImportError(f'--landmarks {path.name}: expected rows of x, y, z, got {line!r}') from None
    points = np.array(numeric, dtype=float) if numeric else np.zeros((0, 3))
    if points.shape != (3, 3):
        raise SceneImportError(f'--landmarks {path.name}: expected three rows of x, y, z')
    return points, None, None


def frame_from_landmarks(bifurcation, cranial, left):
    """The rigid map source -> catheter_base three landmarks define (all in the source frame, m).

    The bifurcation becomes the origin, the direction to the cranial point +z, the direction to the left
    point made orthogonal to z +x, and y = z x x (posterior). Refused: coincident or collinear landmarks.
    """
    bifurcation, cranial, left = (np.asarray(p, dtype=float) for p in (bifurcation, cranial, left))
    up = cranial - bifurcation
    if np.linalg.norm(up) < LANDMARK_SEPARATION:
        raise SceneImportError('--landmarks: the first two points (the bifurcation and the point up the aorta) '
                               f'are within {LANDMARK_SEPARATION * 1e3:g} mm of each other')
    z = up / np.linalg.norm(up)
    across = (left - bifurcation) - np.dot(left - bifurcation, z) * z
    if np.linalg.norm(across) < LANDMARK_SEPARATION:
        raise SceneImportError('--landmarks: the three points are collinear (the left point lies within '
                               f'{LANDMARK_SEPARATION * 1e3:g} mm of the line through the first two)')
    x = across / np.linalg.norm(across)
    rotation = np.vstack([x, np.cross(z, x), z])
    return Registration(rotation, -rotation @ bifurcation, 'landmarks')


def registration_from_landmarks(points, system, units, mirror_x=False):
    """Landmarks (the bifurcation, a point up the aorta, a point to the patient's left) in the source's
    coordinates (``system``, ``units``) as a Registration.

    The source is a patient frame (LPS or RAS as its file says, which DICOM's and Slicer's are), so the left
    point must lie on the patient's left of the aorta in it and the cranial one above the bifurcation; on the
    wrong side the source is mirrored (left-handed) or the landmarks are out of order: refused, saying which.
    """
    points = np.asarray(points, dtype=float)
    source = to_source_frame(points, system, units, mirror_x)
    registration = frame_from_landmarks(*source)
    x, _, z = registration.rotation
    named = f'{system}{" after --mirror-x" if mirror_x else ""}'
    if x[0] <= 0.0:
        raise SceneImportError(
            f'--landmarks: the third point (the patient\'s left) lies on the patient\'s right of the aorta in the '
            f'{named} the source says it is in: {MIRROR_HELP} (or the landmarks '
            'are out of order: the bifurcation, a point up the aorta, a point to the left)')
    if z[2] <= 0.0:
        raise SceneImportError(f'--landmarks: the second point (up the aorta) lies caudal of the bifurcation in '
                               f'the {named} the source says it is in: the landmarks are out of order, or the '
                               'source is mirrored head to foot')
    mirror = ', x mirrored first' if mirror_x else ''
    return Registration(registration.rotation, registration.translation,
                        f'landmarks ({system} {units}{mirror}): bifurcation {_mm(points[0], units)}, '
                        f'up the aorta {_mm(points[1], units)}, left {_mm(points[2], units)}')


def _mm(point, units):
    return '[' + ', '.join(f'{v:.1f}' for v in np.asarray(point) * UNITS[units] * 1e3) + '] mm'


# -- naming -------------------------------------------------------------------


@dataclass(frozen=True)
class Named:
    """What the scene calls one source curve."""
    name: str
    key: str            # the source curve's key as the mapping gave it
    parent: str = ''    # '' for a vessel
    target: bool = True


@dataclass(frozen=True)
class Naming:
    entries: tuple          # of Named, in the scene's order
    access: tuple = ()      # scene names; the first is the default


def naming_from_flags(vessels=(), branches=(), access=(), not_targets=()):
    """``--vessel NAME=KEY``, ``--branch NAME=KEY:PARENT``, ``--access NAME``, ``--not-target NAME``."""
    entries = []
    for text in vessels:
        name, _, key = text.partition('=')
        if not name or not key:
            raise SceneImportError(f'--vessel {text!r}: expected NAME=CURVE')
        entries.append(Named(name.strip(), key.strip()))
    for text in branches:
        name, _, rest = text.partition('=')
        key, _, parent = rest.rpartition(':')
        if not name or not key or not parent:
            raise SceneImportError(f'--branch {text!r}: expected NAME=CURVE:PARENT')
        name = name.strip()
        entries.append(Named(name, key.strip(), parent.strip(), name not in access and name not in not_targets))
    return Naming(tuple(entries), tuple(access))


NAMES_FILE_KEYS = {'name', 'parent', 'target', 'access'}


def read_naming(path):
    """A mapping file: ``curves:`` source curve name or cell index -> {name, parent, target, access}.

        curves:
          0: {name: aorta}
          3: {name: left_renal, parent: aorta}
          5: {name: left_iliac, parent: aorta, target: false, access: true}
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except FileNotFoundError:
        raise SceneImportError(f'--names {path.name}: no such file') from None
    except yaml.YAMLError as exc:
        raise SceneImportError(f'--names {path.name}: {exc}') from None
    curves = data.get('curves') if isinstance(data, dict) else None
    if not isinstance(curves, dict) or set(data) - {'curves'}:
        raise SceneImportError(f'--names {path.name}: expected one mapping "curves:" of source curve -> '
                               '{name, parent, target, access}')
    entries, access = [], []
    for key, entry in curves.items():
        field_name = f'--names {path.name}: curves[{key!r}]'
        if not isinstance(entry, dict) or not isinstance(entry.get('name'), str) or not entry['name']:
            raise SceneImportError(f'{field_name}: expected a mapping with a name')
        unknown = set(entry) - NAMES_FILE_KEYS
        if unknown:
            raise SceneImportError(f'{field_name}: unknown key(s) {sorted(unknown)} (known: {sorted(NAMES_FILE_KEYS)})')
        is_access = bool(entry.get('access', False))
        if is_access:
            access.append(entry['name'])
        target = entry.get('target', bool(entry.get('parent')) and not is_access)
        entries.append(Named(entry['name'], str(key), str(entry.get('parent') or ''), bool(target)))
    return Naming(tuple(entries), tuple(access))


def _match(key, curves, name, source):
    matches = [c for c in curves if key in c.names()]
    if not matches:
        raise SceneImportError(f'{source}: {name}: no curve {key!r} among the curves read: '
                               f'{[c.label for c in curves]}')
    if len(matches) > 1:
        raise SceneImportError(f'{source}: {name}: curve {key!r} is ambiguous '
                               f'({[c.label for c in matches]}); qualify it as FILE:{key}')
    return matches[0]


def join(pieces, key):
    """One curve of several that meet end to end (Slicer's Extract Centerline cuts the aorta at every branch):
    each piece turned to start where the one before ends, a shared junction point kept once."""
    label = f'{key!r} ({" + ".join(p.label for p in pieces)})'
    if len({(p.units, p.system) for p in pieces}) > 1:
        raise SceneImportError(f'{label}: the pieces differ in units or coordinate system')
    first, second = pieces[0], pieces[1]
    ends = [(a, b) for a in (first.points, first.points[::-1]) for b in (second.points, second.points[::-1])]
    flip_first = min(range(4), key=lambda k: np.linalg.norm(ends[k][0][-1] - ends[k][1][0])) >= 2
    points = first.points[::-1] if flip_first else first.points
    radii = first.radii[::-1] if flip_first else first.radii
    for piece in pieces[1:]:
        forward = np.linalg.norm(piece.points[0] - points[-1]) <= np.linalg.norm(piece.points[-1] - points[-1])
        more, more_radii = (piece.points, piece.radii) if forward else (piece.points[::-1], piece.radii[::-1])
        gap = float(np.linalg.norm(more[0] - points[-1]))
        if gap > max(radii[-1], more_radii[0]):
            raise SceneImportError(f'{label}: {piece.label} does not meet the piece before it: {gap:.3g} '
                                   f'{piece.units} apart, more than the lumen\'s radius there')
        if gap <= 1e-9 * max(1.0, float(np.max(np.abs(points)))):
            more, more_radii = more[1:], more_radii[1:]
        points, radii = np.vstack([points, more]), np.concatenate([radii, more_radii])
    files = ' + '.join(dict.fromkeys(p.file for p in pieces))
    return SourceCurve(files, 'joined', key, first.index, points, radii, first.units, first.system)


def resolve(naming, curves, source='the mapping'):
    """({scene name: SourceCurve}, the ids of the curves read that are used); a key ``A+B+C`` joins curves
    end to end; unknown or ambiguous curve keys and repeated names refused."""
    chosen, used = {}, set()
    for entry in naming.entries:
        if entry.name in chosen:
            raise SceneImportError(f'{source}: the name {entry.name!r} is given twice')
        if '+' in entry.key and not any(entry.key in c.names() for c in curves):
            pieces = [_match(key.strip(), curves, entry.name, source) for key in entry.key.split('+')]
            chosen[entry.name] = join(pieces, entry.key)
        else:
            pieces = [_match(entry.key, curves, entry.name, source)]
            chosen[entry.name] = pieces[0]
        used |= {id(p) for p in pieces}
    names = {e.name for e in naming.entries}
    for entry in naming.entries:
        if entry.parent and entry.parent not in names:
            raise SceneImportError(f'{source}: {entry.name}: parent {entry.parent!r} is not a named curve '
                                   f'{sorted(names)}')
    for name in naming.access:
        if name not in names:
            raise SceneImportError(f'{source}: access {name!r} is not a named curve {sorted(names)}')
    return chosen, used


# -- geometry -----------------------------------------------------------------


def arc_lengths(points):
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def resample(points, radii, spacing):
    """Points every ``spacing`` m or a little less, the ends kept; radii interpolated along the arc."""
    keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9])
    points, radii = points[keep], radii[keep]
    arc = arc_lengths(points)
    count = max(1, int(math.ceil(arc[-1] / spacing - 1e-9)))
    s = np.linspace(0.0, arc[-1], count + 1)
    return (np.column_stack([np.interp(s, arc, points[:, k]) for k in range(3)]), np.interp(s, arc, radii))


def trim_branch(points, radii, parent_points, parent_radii, label, parent_name):
    """A branch's centreline from inside its parent's lumen outwards, a shared trunk cut off.

    The parent's lumen is the map's: its centreline's frusta, open beyond its ends. The curve is reversed
    when its far end is the one in the parent's lumen. It then starts in the last run of points inside the
    parent's lumen, TRUNK_OVERLAP points before it diverges from the parent's centreline (VMTK's paths
    repeat the trunk until there), so that it leaves the lumen once. Inside the parent's lumen its radius is
    the one where it leaves it (VMTK's radius there is the parent's, and that lumen would fold at the turn
    into the branch). Returns (points, radii, first index kept of the oriented curve, reversed).
    """
    lumen = Centreline(parent_points, parent_radii).extended()
    depth = lumen.signed_distances(points)
    reversed_ = bool(depth[-1] < depth[0])
    if reversed_:
        points, radii, depth = points[::-1], radii[::-1], depth[::-1]
    inside = np.flatnonzero(depth < 0.0)
    if len(inside) == 0:
        return points, radii, 0, reversed_   # starts outside: the map's check says so, naming the point
    last = inside[-1]
    if last == len(points) - 1:
        raise SceneImportError(f'{label}: never leaves the lumen of its parent {parent_name} '
                               f'(every point of its {len(points)} inside it)')
    first = last
    while first > 0 and depth[first - 1] < 0.0:
        first -= 1
    _, radial = lumen.project(points[first:last + 1])
    local = lumen.radius_at(lumen.project(points[first:last + 1])[0])
    on_trunk = np.flatnonzero(radial <= TRUNK_TOLERANCE * local)
    diverges = first + (on_trunk[-1] if len(on_trunk) else 0)
    start = max(first, diverges - TRUNK_OVERLAP)
    radii = radii.copy()
    radii[start:last + 1] = radii[last + 1]
    return points[start:], radii[start:], start, reversed_


# -- the scene ----------------------------------------------------------------


@dataclass
class ImportedCurve:
    """One named curve on its way into the scene."""
    named: Named
    source: SourceCurve
    points: np.ndarray = None   # catheter_base m, oriented, trimmed and resampled
    radii: np.ndarray = None
    notes: list = field(default_factory=list)


@dataclass
class ImportResult:
    scene: dict          # what the YAML says
    text: str            # the YAML file with its comment block
    messages: list       # lines for stdout: units, registration, defaults
    warnings: list       # lines for stderr: implausible sizes
    unnamed: list        # lines describing the curves left out
    curves: list         # the ImportedCurve of each vessel, then each branch (unrounded)


def _unit_line(curves, mirror_x):
    by_file = {}
    for c in curves:
        by_file.setdefault(c.file, set()).add((c.units, c.system))
    parts = []
    for name, kinds in by_file.items():
        for units, system in sorted(kinds):
            parts.append(f'{name} in {units} ({system}{", x mirrored" if mirror_x else ""}), converted to m '
                         f'(x {UNITS[units]:g})')
    return 'units: ' + '; '.join(parts)


def describe(curve, registration, mirror_x=False):
    """A line for a curve left out: its key, length, mean radius and end points in catheter_base."""
    source = to_source_frame(curve.points, curve.system, curve.units, mirror_x)
    points = registration.apply(source)
    radii = curve.radii * UNITS[curve.units]

    def mm(p):
        return '[' + ', '.join(f'{v * 1e3:.1f}' for v in p) + ']'
    return (f'{curve.label}: {arc_lengths(points)[-1] * 1e3:.1f} mm long, mean radius {radii.mean() * 1e3:.1f} mm, '
            f'from {mm(points[0])} to {mm(points[-1])} mm in catheter_base')


def build_scene(curves, registration, naming, spacing=DEFAULT_SPACING, mirror_x=False, name='imported',
                description='', insertion_limits=None, heading_tolerance_deg=20.0, validate=True):
    """The scene of the named curves; ``validate`` loads it with the map's own checks (errors name the source)."""
    if not spacing > 0.0:
        raise SceneImportError(f'--spacing: {spacing} m is not positive')
    chosen, used = resolve(naming, curves)
    messages = [_unit_line(curves, mirror_x)]
    if mirror_x:
        messages.append("mirror: the source's x flipped (--mirror-x) before anything else")
    messages.append(f'registration: {registration.description}')
    warnings = []
    imported = {}
    for entry in naming.entries:
        source = chosen[entry.name]
        item = ImportedCurve(entry, source)
        points = registration.apply(to_source_frame(source.points, source.system, source.units, mirror_x))
        radii = source.radii * UNITS[source.units]
        if not entry.parent:
            if points[-1, 2] < points[0, 2]:   # a vessel runs distal (caudal) to proximal (cranial)
                points, radii = points[::-1], radii[::-1]
                item.notes.append('reversed (caudal end first)')
        item.points, item.radii = points, radii
        imported[entry.name] = item
    for item in _parents_first(imported):
        entry = item.named
        if entry.parent:
            parent = imported[entry.parent]
            points, radii, start, reversed_ = trim_branch(item.points, item.radii, parent.points, parent.radii,
                                                          f'{entry.name} ({item.source.label})', entry.parent)
            if reversed_:
                item.notes.append('reversed (the end in the parent first)')
            if start:
                item.notes.append(f'its first {start} points (the shared trunk) cut off')
            item.points, item.radii = points, radii
        item.points, item.radii = resample(item.points, item.radii, spacing)

    vessels = [imported[e.name] for e in naming.entries if not e.parent]
    if not vessels:
        raise SceneImportError('the mapping names no vessel (a curve without a parent: the aorta)')
    aorta = imported.get('aorta', vessels[0])
    diameter = 2.0 * float(np.median(aorta.radii))
    if not AORTA_DIAMETER[0] <= diameter <= AORTA_DIAMETER[1]:
        warnings.append(f'warning: {aorta.named.name} is {diameter * 1e3:.2f} mm wide (median), outside '
                        f'{AORTA_DIAMETER[0] * 1e3:.0f}-{AORTA_DIAMETER[1] * 1e3:.0f} mm: are the source units right '
                        '(a model in cm or m read as mm)?')
    if np.linalg.norm(aorta.points[0]) > FAR_FROM_ORIGIN:
        warnings.append(f'warning: {aorta.named.name} starts {np.linalg.norm(aorta.points[0]):.2f} m from '
                        "catheter_base's origin: is the registration's translation in m?")

    access = list(naming.access)
    if insertion_limits is None:
        insertion_limits = _default_insertion_limits(imported, access)
        if insertion_limits is not None:
            messages.append(f'insertion_limits {list(insertion_limits)} m (the default; --insertion-limits MIN,MAX '
                            'sets them)')
    scene = {'name': name,
             'description': description or 'Imported from ' + ', '.join(sorted({c.source.file
                                                                                 for c in imported.values()})),
             'heading_tolerance_deg': float(heading_tolerance_deg)}
    if insertion_limits is not None:
        scene['insertion_limits'] = [float(v) for v in insertion_limits]
    if access:
        scene['access'] = access[0] if len(access) == 1 else access
    scene['vessels'] = [{'name': v.named.name, 'centreline': _rows(v)} for v in vessels]
    branches = [imported[e.name] for e in naming.entries if e.parent]
    if branches:
        scene['branches'] = [{'name': b.named.name, 'parent': b.named.parent, 'target': b.named.target,
                              'centreline': _rows(b)} for b in branches]
    order = vessels + branches
    if validate:
        for branch in _validate(scene, order).branches:
            ostium = branch.centreline.at(branch.ostium)
            messages.append(f'{branch.name}: ostium at [{", ".join(f"{v * 1e3:.1f}" for v in ostium)}] mm, '
                            f'{branch.radius * 1e3:.1f} mm radius, distal angle '
                            f'{math.degrees(branch.distal_angle):.1f} deg, {branch.length * 1e3:.0f} mm past it')
    unnamed = [describe(c, registration, mirror_x) for c in curves if id(c) not in used]
    text = scene_text(scene, _comments(order, messages, spacing))
    return ImportResult(scene, text, messages, warnings, unnamed, order)


def _parents_first(imported):
    """The curves in an order where every parent comes before its branches (cycles refused)."""
    ordered, placed = [], set()

    def place(name, path):
        if name in placed:
            return
        if name in path:
            raise SceneImportError(f'the mapping\'s parents form a cycle: {" -> ".join(path + [name])}')
        parent = imported[name].named.parent
        if parent:
            place(parent, path + [name])
        placed.add(name)
        ordered.append(imported[name])

    for name in imported:
        place(name, [])
    return ordered


def _default_insertion_limits(imported, access):
    """A groin access: from 90 mm down the access branch (at most 90 % of it) to the aorta's length less
    90 mm, as the bundled aorta; from above: the map's own default (None)."""
    vessels = [c for c in imported.values() if not c.named.parent]
    aorta = imported.get('aorta', vessels[0])
    top = round(max(0.0, float(arc_lengths(aorta.points)[-1]) - 0.09), 3)
    if not access:
        return (0.0, top)
    first = imported[access[0]]
    if not first.named.parent:
        return None
    return (-round(min(0.09, 0.9 * float(arc_lengths(first.points)[-1])), 3), top)


_MAP_FIELD = re.compile(r'^(vessels|branches)\[(\d+)\]')


def _validate(scene, order):
    """The map's own checks; a ValueError about a vessel or branch is re-raised naming its source curve."""
    try:
        return scene_from_dict(scene)
    except ValueError as exc:
        message = str(exc)
        match = _MAP_FIELD.match(message)
        if match:
            group = [c for c in order if bool(c.named.parent) == (match.group(1) == 'branches')]
            index = int(match.group(2))
            if index < len(group):
                item = group[index]
                raise SceneImportError(f'{item.named.name} (from {item.source.label}): {message}') from None
        raise SceneImportError(f'the scene: {message}') from None


def _rows(item):
    return [[_round(v) for v in p] + [_round(r)] for p, r in zip(item.points, item.radii)]


def _round(value):
    return round(float(value), ROUNDING) + 0.0   # + 0.0: no -0.0 in the file


def _comments(order, messages, spacing):
    lines = ['Imported by import_scene (catheter_navigation) from a CT segmentation\'s centrelines.',
             'Frame catheter_base: right-handed LPS (x to the patient\'s left, y posterior, z cranial), in m;',
             f'every value rounded to 0.1 mm, the centrelines resampled every {spacing * 1e3:g} mm or less.']
    lines += messages
    lines.append('Sources:')
    for item in order:
        c = item.source
        kind = f'{item.named.parent} branch' if item.named.parent else 'vessel'
        notes = '; '.join(item.notes)
        lines.append(f'  {item.named.name} ({kind}): {c.label}, {len(c.points)} points in {c.units} {c.system}'
                     f'{"; " + notes if notes else ""}')
    return lines


def scene_text(scene, comments):
    """The YAML file: the comment block, then the scene, one centreline row per line."""
    out = [f'# {line}' for line in comments]
    for key in ('name', 'description', 'heading_tolerance_deg', 'insertion_limits', 'access'):
        if key in scene:
            out.append(f'{key}: {_flow(scene[key])}')
    for group in ('vessels', 'branches'):
        if group not in scene:
            continue
        out.append(f'{group}:')
        for entry in scene[group]:
            first = True
            for key, value in entry.items():
                if key == 'centreline':
                    continue
                out.append(f'  {"- " if first else "  "}{key}: {_flow(value)}')
                first = False
            out.append('    centreline:   # [x, y, z, r] m')
            out += [f'      - {_flow(row)}' for row in entry['centreline']]
    return '\n'.join(out) + '\n'


def _flow(value):
    return yaml.safe_dump(value, default_flow_style=True, width=1_000_000).strip().removesuffix('...').strip()

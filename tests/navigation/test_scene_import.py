"""import_scene (catheter_navigation.scene_import and its command line) on centreline files the tests write:
a VMTK .vtp (written with vtk itself), 3D Slicer .mrk.json (in the schema's shape, LPS and RAS), CSV.

The anatomy is built in catheter_base (m): an aorta 20 mm wide up z from the bifurcation, a left renal
leaving it at 115 mm, a left iliac down to the left; then moved into a source frame (mm) by a known rigid
motion, and the imported scene must give that geometry back.
"""

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from catheter_navigation import scene_import as si
from catheter_navigation.import_scene import main
from catheter_navigation.vessel_map import load_scene

AORTA_RADIUS = 0.010
TOP = 0.200
RENAL_HEIGHT = 0.115       # where the renal's path turns off the trunk
RENAL_ANGLE = math.radians(75.0)   # distal angle: from the caudal aorta
RENAL_TURN_RADIUS = 0.006
RENAL_RADIUS = 0.003
ILIAC_ANGLE = math.radians(30.0)
ILIAC_TURN_RADIUS = 0.040
ILIAC_RADIUS = 0.005
STEP = 0.0005              # m between a path's points, as VMTK writes them densely
# The landmarks in catheter_base: the bifurcation, up the aorta, to the patient's left.
LANDMARKS = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.15], [0.04, 0.0, 0.05]])


def _path_turning_off(z0, angle, turn_radius, straight, radius, azimuth=0.0):
    """A VMTK source-to-target path: from the aorta's top down its centreline to z0, then a turn of
    ``angle`` towards the azimuth, then ``straight`` m along the branch; radii the aorta's on the trunk, the
    branch's after the turn. Returns (points (N, 3), radii (N,)) in m, catheter_base."""
    down = np.array([0.0, 0.0, -1.0])
    across = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
    trunk = np.linspace(TOP, z0, int(round((TOP - z0) / STEP)) + 1)
    points = [np.array([0.0, 0.0, z]) for z in trunk]
    radii = [AORTA_RADIUS] * len(points)
    start = points[-1]
    turn = np.linspace(0.0, angle, int(math.ceil(angle * turn_radius / STEP)) + 1)[1:]
    for theta in turn:
        points.append(start + turn_radius * (math.sin(theta) * down + (1.0 - math.cos(theta)) * across))
        radii.append(AORTA_RADIUS + (radius - AORTA_RADIUS) * theta / angle)
    direction = math.cos(angle) * down + math.sin(angle) * across
    corner = points[-1]
    for s in np.arange(STEP, straight + STEP / 2, STEP):
        points.append(corner + s * direction)
        radii.append(radius)
    return np.array(points), np.array(radii)


def _expected_ostium(z0, angle, turn_radius, azimuth=0.0):
    """Where a path of _path_turning_off leaves the aorta's lumen (on its straight part)."""
    across = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
    down = np.array([0.0, 0.0, -1.0])
    corner = np.array([0.0, 0.0, z0]) + turn_radius * (math.sin(angle) * down + (1.0 - math.cos(angle)) * across)
    direction = math.cos(angle) * down + math.sin(angle) * across
    s = (AORTA_RADIUS - turn_radius * (1.0 - math.cos(angle))) / math.sin(angle)
    return corner + s * direction


def anatomy():
    """The three VMTK paths (source seed at the aorta's top): to the bifurcation, the left renal, the left
    iliac; in catheter_base, m."""
    aorta = (np.array([[0.0, 0.0, z] for z in np.linspace(TOP, 0.0, int(round(TOP / STEP)) + 1)]),
             np.full(int(round(TOP / STEP)) + 1, AORTA_RADIUS))
    renal = _path_turning_off(RENAL_HEIGHT, RENAL_ANGLE, RENAL_TURN_RADIUS, 0.07, RENAL_RADIUS)
    iliac = _path_turning_off(0.0, ILIAC_ANGLE, ILIAC_TURN_RADIUS, 0.10, ILIAC_RADIUS)
    return [aorta, renal, iliac]


def rotation(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


# The source frame: catheter_base = R (source_m) + t, i.e. source_m = R^T (catheter_base - t).
R_KNOWN = rotation([0.3, -0.5, 0.8], math.radians(35.0))
T_KNOWN = np.array([0.012, -0.030, 0.250])


def to_source_mm(points, r=R_KNOWN, t=T_KNOWN):
    return (np.asarray(points) - t) @ r * 1e3


def write_vtp(path, paths, radius_array=si.VMTK_RADIUS_ARRAY, transform=to_source_mm):
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData, vtkPolyLine
    from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

    points, lines, radii = vtkPoints(), vtkCellArray(), []
    for centre, radius in paths:
        line = vtkPolyLine()
        line.GetPointIds().SetNumberOfIds(len(centre))
        for k, p in enumerate(transform(centre)):
            line.GetPointIds().SetId(k, points.InsertNextPoint(*p))
        lines.InsertNextCell(line)
        radii += list(radius * 1e3)
    data = vtkPolyData()
    data.SetPoints(points)
    data.SetLines(lines)
    array = numpy_to_vtk(np.array(radii), deep=True)
    array.SetName(radius_array)
    data.GetPointData().AddArray(array)
    writer = vtkXMLPolyDataWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(data)
    assert writer.Write() == 1
    return path


def write_markups(path, curves, system='LPS', units='mm'):
    """A Slicer markups file of curves {name: (points_mm_in_LPS, radii_mm)}, written in ``system``."""
    flip = np.array([-1.0, -1.0, 1.0]) if system == 'RAS' else np.ones(3)
    scale = 1e3 if units == 'um' else 1.0
    markups = []
    for name, (points, radii) in curves.items():
        markups.append({
            'type': 'Curve', 'coordinateSystem': system, 'coordinateUnits': units, 'name': name,
            'locked': False, 'labelFormat': '%N-%d',
            'controlPoints': [{'id': str(k + 1), 'label': f'{name}-{k + 1}', 'position': list(p * flip * scale),
                               'orientation': [-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0],
                               'selected': True, 'locked': False, 'visibility': True, 'positionStatus': 'defined'}
                              for k, p in enumerate(points)],
            'measurements': [{'name': 'length', 'enabled': True, 'units': 'mm', 'printFormat': '%5.1f %s'},
                             {'name': 'Radius', 'enabled': False, 'units': 'mm',
                              'controlPointValues': list(radii * scale)}],
            'display': {'visibility': True, 'opacity': 1.0}})
    path.write_text(json.dumps({'@schema': 'https://raw.githubusercontent.com/slicer/slicer/master/Modules/'
                                           'Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#',
                                'markups': markups}))
    return path


def landmark_text(points_m=LANDMARKS, transform=to_source_mm):
    return ';'.join(','.join(f'{v:.9f}' for v in p) for p in transform(points_m))


FLAGS = ['--vessel', 'aorta=0', '--branch', 'left_renal=1:aorta', '--branch', 'left_iliac=2:aorta',
         '--access', 'left_iliac']


def run_main(argv, capsys):
    """main(argv)'s exit code (0 when it returns), stdout and stderr."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def check_scene(path):
    """The scene loads and holds the anatomy: the renal's ostium and distal angle, the iliac's angle."""
    scene = load_scene(path)
    aorta = scene.vessels[0]
    assert np.allclose(aorta.start, [0.0, 0.0, 0.0], atol=1e-4) and np.allclose(aorta.end, [0, 0, TOP], atol=1e-4)
    renal = next(b for b in scene.branches if b.name == 'left_renal')
    ostium = renal.centreline.at(renal.ostium)
    assert np.linalg.norm(ostium - _expected_ostium(RENAL_HEIGHT, RENAL_ANGLE, RENAL_TURN_RADIUS)) < 3e-4
    assert math.degrees(renal.distal_angle) == pytest.approx(math.degrees(RENAL_ANGLE), abs=0.5)
    assert renal.radius == pytest.approx(RENAL_RADIUS, abs=1e-4) and renal.target
    iliac = next(b for b in scene.branches if b.name == 'left_iliac')
    assert math.degrees(iliac.distal_angle) == pytest.approx(math.degrees(ILIAC_ANGLE), abs=0.5)
    assert not iliac.target and scene.access == 'left_iliac'
    return scene


# -- the three sources -----------------------------------------------------------


def test_a_vmtk_file_by_matrix_gives_the_anatomy_back(tmp_path, capsys):
    vtp = write_vtp(tmp_path / 'centerlines.vtp', anatomy())
    matrix = np.eye(4)
    matrix[:3, :3], matrix[:3, 3] = R_KNOWN * 1e-3, T_KNOWN   # source mm -> catheter_base m
    np.savetxt(tmp_path / 'registration.txt', matrix)
    out_file = tmp_path / 'scene_lab.yaml'
    code, out, err = run_main([vtp, '--matrix', tmp_path / 'registration.txt', *FLAGS, '--output', out_file], capsys)
    assert code == 0, err
    assert 'centerlines.vtp in mm' in out and 'converted to m' in out
    assert 'units:' in out_file.read_text() and 'centerlines.vtp cell 1' in out_file.read_text()
    assert err == ''
    scene = check_scene(out_file)
    assert scene.name == 'lab'


def test_a_vmtk_file_by_landmarks_and_a_names_file(tmp_path, capsys):
    vtp = write_vtp(tmp_path / 'centerlines.vtp', anatomy())
    names = tmp_path / 'names.yaml'
    names.write_text('curves:\n  0: {name: aorta}\n  1: {name: left_renal, parent: aorta}\n'
                     '  2: {name: left_iliac, parent: aorta, target: false, access: true}\n')
    code, out, err = run_main([vtp, '--landmarks=' + landmark_text(), '--names', names,
                               '--output', tmp_path / 'scene.yaml'], capsys)
    assert code == 0, err
    check_scene(tmp_path / 'scene.yaml')


def test_paths_from_the_groin_up_are_turned_round(tmp_path, capsys):
    """VMTK's source seed at a branch's far end: every cell runs the other way; the scene is the same."""
    vtp = write_vtp(tmp_path / 'centerlines.vtp', [(p[::-1], r[::-1]) for p, r in anatomy()])
    code, out, err = run_main([vtp, '--landmarks=' + landmark_text(), *FLAGS, '--output', tmp_path / 'scene.yaml'],
                              capsys)
    assert code == 0, err
    assert 'reversed (the end in the parent first)' in (tmp_path / 'scene.yaml').read_text()
    check_scene(tmp_path / 'scene.yaml')


def test_a_curve_left_unnamed_is_listed_and_left_out(tmp_path, capsys):
    vtp = write_vtp(tmp_path / 'centerlines.vtp', anatomy())
    code, out, err = run_main([vtp, '--landmarks=' + landmark_text(), '--vessel', 'aorta=0',
                               '--branch', 'left_iliac=2:aorta', '--output', tmp_path / 'scene.yaml'], capsys)
    assert code == 0, err
    listed = out.split('left out (not named):')[1]
    assert 'centerlines.vtp cell 1' in listed and 'mean radius' in listed and 'mm in catheter_base' in listed
    assert [b.name for b in load_scene(tmp_path / 'scene.yaml').branches] == ['left_iliac']


@pytest.mark.parametrize('system', ['LPS', 'RAS'])
def test_slicer_curves_in_lps_or_ras_give_the_same_scene(tmp_path, capsys, system):
    aorta, renal, iliac = anatomy()
    # Slicer's Extract Centerline: one curve per branch, the aorta's from the top down
    curves = {'Centerline curve (0)': (to_source_mm(aorta[0]), aorta[1] * 1e3),
              'Centerline curve (1)': (to_source_mm(renal[0]), renal[1] * 1e3),
              'Centerline curve (2)': (to_source_mm(iliac[0]), iliac[1] * 1e3)}
    mrk = write_markups(tmp_path / 'centerlines.mrk.json', curves, system)
    landmarks = tmp_path / 'landmarks.mrk.json'
    landmarks.write_text(json.dumps({'markups': [{
        'type': 'Fiducial', 'coordinateSystem': system,
        'controlPoints': [{'position': list(p * (np.array([-1, -1, 1]) if system == 'RAS' else 1))}
                          for p in to_source_mm(LANDMARKS)]}]}))
    code, out, err = run_main([mrk, '--landmarks', landmarks, '--vessel', 'aorta=Centerline curve (0)',
                               '--branch', 'left_renal=Centerline curve (1):aorta',
                               '--branch', 'left_iliac=Centerline curve (2):aorta', '--access', 'left_iliac',
                               '--output', tmp_path / 'scene.yaml'], capsys)
    assert code == 0, err
    assert f'({system})' in out
    check_scene(tmp_path / 'scene.yaml')


def test_slicer_branch_curves_with_the_aorta_cut_at_the_renal_are_joined(tmp_path, capsys):
    """Extract Centerline's curve tree: the aorta cut at each branch point, each branch from its junction."""
    aorta, renal, iliac = anatomy()
    junction = int(round((TOP - RENAL_HEIGHT) / STEP))
    on_trunk = int(round(TOP / STEP)) + 1
    curves = {'Centerline curve (0)': (to_source_mm(aorta[0][:junction + 1]), aorta[1][:junction + 1] * 1e3),
              'Centerline curve (1)': (to_source_mm(renal[0][junction:]), renal[1][junction:] * 1e3),
              'Centerline curve (2)': (to_source_mm(aorta[0][junction:]), aorta[1][junction:] * 1e3),
              'Centerline curve (3)': (to_source_mm(iliac[0][on_trunk - 1:]), iliac[1][on_trunk - 1:] * 1e3)}
    mrk = write_markups(tmp_path / 'tree.mrk.json', curves)
    names = tmp_path / 'names.yaml'
    names.write_text('curves:\n  "Centerline curve (2)+Centerline curve (0)": {name: aorta}\n'
                     '  "Centerline curve (1)": {name: left_renal, parent: aorta}\n'
                     '  "Centerline curve (3)": {name: left_iliac, parent: aorta, access: true}\n')
    code, out, err = run_main([mrk, '--landmarks=' + landmark_text(), '--names', names,
                               '--output', tmp_path / 'scene.yaml'], capsys)
    assert code == 0, err
    assert "curves 'Centerline curve (2)+Centerline curve (0)'" in (tmp_path / 'scene.yaml').read_text()
    check_scene(tmp_path / 'scene.yaml')


def test_pieces_that_do_not_meet_are_refused(tmp_path, capsys):
    aorta = anatomy()[0]
    curves = {'low': (to_source_mm(aorta[0][:100]), aorta[1][:100] * 1e3),
              'high': (to_source_mm(aorta[0][150:]), aorta[1][150:] * 1e3)}
    mrk = write_markups(tmp_path / 'tree.mrk.json', curves)
    code, out, err = run_main([mrk, '--landmarks=' + landmark_text(), '--vessel', 'aorta=low+high',
                               '--output', tmp_path / 'scene.yaml'], capsys)
    assert code == 2 and "tree.mrk.json curve 'high' does not meet the piece before it" in err


def test_slicer_micrometres_are_converted(tmp_path):
    aorta = anatomy()[0]
    mrk = write_markups(tmp_path / 'a.mrk.json', {'aorta': (to_source_mm(aorta[0]), aorta[1] * 1e3)}, units='um')
    curve, = si.read_sources([mrk])
    assert curve.units == 'um'
    points = si.to_source_frame(curve.points, curve.system, curve.units)
    assert np.allclose(points, to_source_mm(aorta[0]) * 1e-3)


def test_csv_files_one_per_vessel_in_cm(tmp_path, capsys):
    files = []
    for name, (points, radii) in zip(['aorta', 'renal', 'iliac'], anatomy()):
        rows = np.column_stack([to_source_mm(points) / 10.0, radii * 1e2])   # cm
        path = tmp_path / f'{name}.csv'
        path.write_text('x,y,z,r\n' + '\n'.join(','.join(f'{v:.9f}' for v in row) for row in rows) + '\n')
        files.append(path)
    landmarks = landmark_text(transform=lambda p: to_source_mm(p) / 10)
    code, out, err = run_main([*files, '--units', 'cm', '--landmarks=' + landmarks,
                               '--vessel', 'aorta=aorta', '--branch', 'left_renal=renal:aorta',
                               '--branch', 'left_iliac=iliac.csv:aorta', '--access', 'left_iliac',
                               '--output', tmp_path / 'scene.yaml'], capsys)
    assert code == 0, err
    assert 'aorta.csv in cm' in out and '(x 0.01)' in out
    check_scene(tmp_path / 'scene.yaml')


def test_a_model_in_the_wrong_units_is_warned_about(tmp_path, capsys):
    def in_cm(points):
        return to_source_mm(points) / 10.0
    points, radii = anatomy()[0]
    vtp = write_vtp(tmp_path / 'centerlines.vtp', [(points, radii / 10.0)], transform=in_cm)  # in cm, read as mm
    code, out, err = run_main([vtp, '--landmarks=' + landmark_text(transform=in_cm), '--vessel', 'aorta=0',
                               '--output', tmp_path / 'scene.yaml'], capsys)
    assert code == 0, err
    assert 'aorta is 2.00 mm wide' in err and 'cm or m' in err


# -- registration -------------------------------------------------------------


def test_a_matrix_in_mm_or_m_recovers_the_rotation():
    for scale in (1e-3, 1.0):
        matrix = np.eye(4)
        matrix[:3, :3], matrix[:3, 3] = R_KNOWN * scale, T_KNOWN
        registration = si.registration_from_matrix(matrix)
        assert np.max(np.abs(registration.rotation - R_KNOWN)) < 1e-9
        assert np.max(np.abs(registration.translation - T_KNOWN)) < 1e-12
        source = np.array([[10.0, -20.0, 30.0]])
        assert np.allclose(registration.apply(source * (1e-3 if scale == 1e-3 else 1.0)),
                           source @ R_KNOWN.T * (1e-3 if scale == 1e-3 else 1.0) + T_KNOWN, atol=1e-12)


def test_a_matrix_from_a_npy_file(tmp_path):
    matrix = np.eye(4)
    matrix[:3, :3], matrix[:3, 3] = R_KNOWN * 1e-3, T_KNOWN
    np.save(tmp_path / 'm.npy', matrix)
    assert np.array_equal(si.read_matrix(tmp_path / 'm.npy'), matrix)


def test_landmarks_recover_a_known_rotation():
    registration = si.registration_from_landmarks(to_source_mm(LANDMARKS), 'LPS', 'mm')
    assert np.max(np.abs(registration.rotation - R_KNOWN)) < 1e-9
    assert np.max(np.abs(registration.translation - T_KNOWN)) < 1e-9


def test_ras_landmarks_are_the_same_frame():
    ras = to_source_mm(LANDMARKS) * np.array([-1.0, -1.0, 1.0])
    registration = si.registration_from_landmarks(ras, 'RAS', 'mm')
    lps = registration.apply(si.to_source_frame(ras, 'RAS', 'mm'))
    assert np.max(np.abs(lps - LANDMARKS)) < 1e-9


def test_a_mirrored_source_is_refused_and_mirror_x_fixes_it(tmp_path, capsys):
    def mirrored(points):
        return to_source_mm(points) * np.array([-1.0, 1.0, 1.0])   # a mesh exported mirrored in x
    vtp = write_vtp(tmp_path / 'centerlines.vtp', anatomy(), transform=mirrored)
    argv = [vtp, '--landmarks=' + landmark_text(transform=mirrored), *FLAGS, '--output', tmp_path / 'scene.yaml']
    code, out, err = run_main(argv, capsys)
    assert code == 2 and "patient's right" in err and '--mirror-x' in err
    assert not (tmp_path / 'scene.yaml').exists()
    code, out, err = run_main(argv + ['--mirror-x'], capsys)
    assert code == 0, err
    assert '--mirror-x' in out and 'x mirrored' in (tmp_path / 'scene.yaml').read_text()
    check_scene(tmp_path / 'scene.yaml')


def test_a_mirroring_or_scaling_matrix_is_refused(tmp_path, capsys):
    vtp = write_vtp(tmp_path / 'centerlines.vtp', anatomy())
    for name, linear, words in [('mirror', np.diag([-1e-3, 1e-3, 1e-3]), ['determinant is negative', 'mirror']),
                                ('scale', np.eye(3) * 2e-3, ['not rigid', 'scales by 0.002']),
                                ('shear', np.array([[1e-3, 1e-4, 0], [0, 1e-3, 0], [0, 0, 1e-3]]),
                                 ['not rigid', 'orthonormal'])]:
        matrix = np.eye(4)
        matrix[:3, :3] = linear
        np.savetxt(tmp_path / f'{name}.csv', matrix, delimiter=',')
        code, out, err = run_main([vtp, '--matrix', tmp_path / f'{name}.csv', *FLAGS,
                                   '--output', tmp_path / 'scene.yaml'], capsys)
        assert code == 2 and f'{name}.csv' in err and all(w in err for w in words), err


def test_collinear_landmarks_are_refused(tmp_path, capsys):
    vtp = write_vtp(tmp_path / 'centerlines.vtp', anatomy())
    for text, words in [('0,0,0;0,0,100;0,0,50', 'collinear'), ('0,0,0;0,0,0.5;30,0,0', 'within 1 mm')]:
        code, out, err = run_main([vtp, '--landmarks', text, *FLAGS, '--output', tmp_path / 'scene.yaml'], capsys)
        assert code == 2 and words in err, err


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(axis=st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(lambda a: np.linalg.norm(a) > 0.1),
       angle=st.floats(0.0, math.radians(80.0)),
       shift=st.tuples(*[st.floats(-0.5, 0.5)] * 3))
def test_landmarks_of_any_rigidly_moved_anatomy_give_the_same_scene(axis, angle, shift):
    """A patient frame (the left landmark on the left, the cranial one above): within 80 deg of turn of
    the reference; the scene must not depend on where the source had the anatomy."""
    naming = si.naming_from_flags(['aorta=0'], ['left_renal=1:aorta', 'left_iliac=2:aorta'], ['left_iliac'])

    def imported(r, t):
        curves = [si._checked_curve('c.vtp', 'cell', str(i), i, to_source_mm(p, r, t), radii * 1e3, 'mm', 'LPS')
                  for i, (p, radii) in enumerate(anatomy())]
        registration = si.registration_from_landmarks(to_source_mm(LANDMARKS, r, t), 'LPS', 'mm')
        return si.build_scene(curves, registration, naming, validate=False)

    reference = imported(np.eye(3), np.zeros(3))
    moved = imported(rotation(axis, angle), np.array(shift))
    for a, b in zip(reference.curves, moved.curves):
        assert a.named == b.named and len(a.points) == len(b.points)
        assert np.max(np.abs(a.points - b.points)) < 1e-9 and np.max(np.abs(a.radii - b.radii)) < 1e-12


# -- bad files exit 2, naming what is wrong -----------------------------------------


def test_a_vtp_without_the_radius_array_names_it(tmp_path, capsys):
    vtp = write_vtp(tmp_path / 'centerlines.vtp', anatomy(), radius_array='Radius')
    argv = [vtp, '--landmarks=' + landmark_text(), *FLAGS, '--output', tmp_path / 'scene.yaml']
    code, out, err = run_main(argv, capsys)
    assert code == 2 and 'centerlines.vtp' in err and 'MaximumInscribedSphereRadius' in err and "['Radius']" in err
    code, out, err = run_main(argv + ['--radius-array', 'Radius'], capsys)
    assert code == 0, err


def test_a_nan_point_is_named(tmp_path, capsys):
    paths = anatomy()
    paths[1][0][7] = np.nan
    vtp = write_vtp(tmp_path / 'centerlines.vtp', paths)
    code, out, err = run_main([vtp, '--landmarks=' + landmark_text(), *FLAGS, '--output', tmp_path / 's.yaml'], capsys)
    assert code == 2 and 'centerlines.vtp cell 1: point 7 is not finite' in err


def test_a_curve_of_one_point_is_named(tmp_path, capsys):
    mrk = write_markups(tmp_path / 'c.mrk.json', {'lonely': (np.zeros((1, 3)), np.ones(1))})
    code, out, err = run_main([mrk, '--landmarks', '0,0,0;0,0,100;30,0,0', '--vessel', 'aorta=lonely',
                               '--output', tmp_path / 's.yaml'], capsys)
    assert code == 2 and "c.mrk.json curve 'lonely': 1 point(s)" in err


def test_a_slicer_curve_without_radius_is_named(tmp_path, capsys):
    mrk = write_markups(tmp_path / 'c.mrk.json', {'aorta': (np.zeros((3, 3)) + [[0, 0, 0], [0, 0, 1], [0, 0, 2]],
                                                            np.ones(3))})
    data = json.loads(mrk.read_text())
    data['markups'][0]['measurements'] = data['markups'][0]['measurements'][:1]
    mrk.write_text(json.dumps(data))
    code, out, err = run_main([mrk, '--landmarks', '0,0,0;0,0,100;30,0,0', '--vessel', 'aorta=aorta',
                               '--output', tmp_path / 's.yaml'], capsys)
    assert code == 2 and "c.mrk.json curve 'aorta'" in err and "'Radius'" in err


def test_unknown_curve_names_in_the_mapping_are_refused(tmp_path, capsys):
    vtp = write_vtp(tmp_path / 'centerlines.vtp', anatomy())
    names = tmp_path / 'names.yaml'
    names.write_text('curves:\n  0: {name: aorta}\n  7: {name: left_renal, parent: aorta}\n')
    code, out, err = run_main([vtp, '--landmarks=' + landmark_text(), '--names', names,
                               '--output', tmp_path / 's.yaml'], capsys)
    assert code == 2 and "left_renal: no curve '7'" in err and 'centerlines.vtp cell 2' in err


def test_a_branch_that_never_leaves_its_parent_is_named(tmp_path, capsys):
    aorta, renal, iliac = anatomy()
    inside = (renal[0][:-140], renal[1][:-140])    # the renal's path cut off inside the aorta's lumen
    vtp = write_vtp(tmp_path / 'centerlines.vtp', [aorta, inside, iliac])
    code, out, err = run_main([vtp, '--landmarks=' + landmark_text(), *FLAGS, '--output', tmp_path / 's.yaml'], capsys)
    assert code == 2 and 'left_renal' in err and 'centerlines.vtp cell 1' in err and 'never leaves' in err


def test_a_branch_that_starts_outside_its_parent_is_refused_by_the_map_naming_the_source(tmp_path, capsys):
    aorta, renal, iliac = anatomy()
    outside = np.flatnonzero(np.abs(renal[0][:, 0]) > 0.012)[0]
    vtp = write_vtp(tmp_path / 'centerlines.vtp', [aorta, (renal[0][outside:], renal[1][outside:]), iliac])
    code, out, err = run_main([vtp, '--landmarks=' + landmark_text(), *FLAGS, '--output', tmp_path / 's.yaml'], capsys)
    assert code == 2 and 'left_renal (from centerlines.vtp cell 1)' in err and 'must start inside' in err


def test_a_missing_file_and_nothing_named(tmp_path, capsys):
    code, out, err = run_main([tmp_path / 'nothing.vtp', '--landmarks', '0,0,0;0,0,1;1,0,0',
                               '--output', tmp_path / 's.yaml'], capsys)
    assert code == 2 and 'nothing.vtp: no such file' in err
    vtp = write_vtp(tmp_path / 'centerlines.vtp', anatomy())
    code, out, err = run_main([vtp, '--landmarks=' + landmark_text(), '--output', tmp_path / 's.yaml'], capsys)
    assert code == 2 and 'no curve named' in err and out.count('centerlines.vtp cell') == 3

"""The bundled aaa and aaa_fevar scenes load with the map model from both accesses, as the paper's phantom and the
literature describe them: caudal distal angles within the aaa family's ranges, no folded lumen, the graft's
fenestrations where the branches cross it."""

import math

import numpy as np
import pytest
import yaml

from catheter_navigation.vessel_map import load_scene, scene_path
from catheter_evaluation import anatomies, shapes

RANGES = anatomies.FAMILY_RANGES['aaa']
TOLERANCE = math.radians(anatomies.MEASURED_ANGLE_TOLERANCE_DEG)


def _data(name):
    return yaml.safe_load(scene_path(name).read_text())


def _by(scene):
    return {b.name: b for b in scene.branches}


@pytest.mark.parametrize('name', ('aaa', 'aaa_fevar'))
@pytest.mark.parametrize('access', (None, 'left_iliac', 'aorta'))
def test_the_scene_loads_from_each_access(name, access):
    scene = load_scene(name, access=access)
    assert [a.name for a in scene.accesses] == ['left_iliac', 'aorta']
    assert scene.access_from_above is (access == 'aorta')
    assert scene.insertion_limits == ((0.0, 0.185) if access == 'aorta' else (-0.09, 0.115))
    targets = ['left_renal', 'right_renal', 'superior_mesenteric']
    assert scene.targets == (targets + ['inferior_mesenteric', 'celiac_trunk'] if name == 'aaa' else targets)
    for b in scene.branches:
        if b.name in RANGES['distal_angle_deg']:
            low, high = RANGES['distal_angle_deg'][b.name]
            assert math.radians(low) - TOLERANCE <= b.distal_angle <= math.radians(high) + TOLERANCE, b.name
        assert math.isclose(b.turn, b.distal_angle if access == 'aorta' else math.pi - b.distal_angle)


@pytest.mark.parametrize('name', ('aaa', 'aaa_fevar'))
def test_no_lumen_folds(name):
    data = _data(name)
    for entry in data['vessels'] + data['branches'] + data.get('grafts', []):
        assert shapes.line(entry['centreline']).first_fold() is None, entry['name']


def test_the_phantom_as_the_literature_has_it():
    scene = load_scene('aaa')
    aorta, = scene.vessels
    line = aorta.centreline
    by = _by(scene)
    # the sac: 55 mm wide, about 80 mm long, below a 15-25 mm neck under the lowest renal
    assert math.isclose(2 * float(np.max(line.radii)), 0.055, abs_tol=0.0005)
    # from the aorta above the bifurcation (7 mm) at 10 mm to the neck (11 mm) at 90 mm, widest between
    assert float(line.radius_at(0.010)) <= 0.0071 and float(line.radius_at(0.090)) <= 0.0111
    assert math.isclose(float(line.radius_at(0.050)), 0.0275, abs_tol=3e-4)
    ostium_height = {n: line.project(b.point(0.0)[None])[0][0] for n, b in by.items()}
    lowest_renal = min(ostium_height['left_renal'], ostium_height['right_renal'])
    assert 0.015 <= lowest_renal - 0.090 <= 0.025
    # renals ~6 mm apart, the SMA ~6 mm above, the celiac 15-22 mm above the SMA, the IMA 30-40 mm up, from the sac
    assert math.isclose(abs(ostium_height['right_renal'] - ostium_height['left_renal']), 0.006, abs_tol=1e-4)
    assert 0.015 <= ostium_height['celiac_trunk'] - ostium_height['superior_mesenteric'] <= 0.022
    assert 0.030 <= ostium_height['inferior_mesenteric'] <= 0.040
    assert 0.0037 <= 2 * by['inferior_mesenteric'].radius <= 0.0040
    for name in ('left_renal', 'right_renal'):
        assert 0.0027 <= by[name].radius <= 0.0035
    # SMA 38-65 deg from the caudal aorta, anterior; the IMA anterior-left
    assert math.radians(38) <= by['superior_mesenteric'].distal_angle <= math.radians(65)
    assert by['superior_mesenteric'].direction[1] < -0.5
    assert by['inferior_mesenteric'].direction[0] > 0 and by['inferior_mesenteric'].direction[1] < 0
    # Beregi's axial angles: the right renal anterior (+24 deg), the left a little posterior (-11 deg)
    # (in the axial plane of the aorta there: normal to its tangent)
    for name, anterior in (('right_renal', 24.0), ('left_renal', -11.0)):
        d = by[name].direction
        t = line.tangent_at(ostium_height[name])
        e1 = shapes.unit(np.array([1.0, 0.0, 0.0]) - t[0] * t)
        e2 = np.cross(t, e1)    # posterior
        assert math.isclose(math.degrees(math.atan2(-np.dot(d, e2), abs(np.dot(d, e1)))), anterior,
                            abs_tol=0.5), name
    # the common iliacs curve backwards, ~35 deg between them; the aorta's tangent turns ~20 deg
    iliacs = [by['left_iliac'], by['right_iliac']]
    starts = [shapes.unit(b.point(0.010) - b.point(0.0)) for b in iliacs]
    assert math.isclose(math.degrees(math.acos(float(np.dot(*starts)))), 35.0, abs_tol=0.5)
    for b in iliacs:
        assert b.point(0.055)[1] > b.point(0.020)[1] + 0.002    # posterior
        assert 0.0042 <= float(b.centreline.radius_at(0.030)) <= 0.005
    turn = math.degrees(math.acos(float(np.dot(line.tangent_at(0.0), line.tangent_at(line.length)))))
    assert math.isclose(turn, 20.0, abs_tol=1.0)


def test_the_fenestrated_graft():
    scene = load_scene('aaa_fevar')
    graft, = scene.grafts
    aorta, = scene.vessels
    holes = {f.target: f for f in graft.fenestrations}
    assert {n: 2 * f.radius for n, f in holes.items()} == {'left_renal': 0.006, 'right_renal': 0.006,
                                                            'superior_mesenteric': 0.008}
    # 10-20 % over the neck's radius where it seals
    neck = float(aorta.centreline.radius_at(0.100))
    assert 1.10 * neck <= float(np.max(graft.centreline.radii)) <= 1.20 * neck
    # each fenestration where its branch's centreline crosses the graft's wall
    for name, hole in holes.items():
        _, radial = graft.centreline.project(hole.centre[None])
        assert math.isclose(float(radial[0]), float(graft.centreline.radius_at(
            graft.centreline.project(hole.centre[None])[0][0])), abs_tol=2e-4), name
    # down into the left common iliac; the IMA covered and no target
    left_iliac = _by(scene)['left_iliac']
    _, off = left_iliac.centreline.project(graft.centreline.points[:1])
    assert float(off[0]) < 1e-3
    assert 'inferior_mesenteric' not in scene.targets

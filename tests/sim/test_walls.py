"""The scene's walls as MuJoCo geoms: the lumens clear, the ostia open, no gap a catheter could pass."""

import math

import mujoco
import numpy as np
import pytest

from catheter_navigation.lumen import scene_lumens, wall_depth, wall_depths
from catheter_navigation.vessel_map import load_scene, scene_from_dict
from catheter_sim.physics.walls import (WallSettings, add_wall_geoms, check_walls, quaternion_matrix,
                                        wall_pieces, walls_model)

CATHETER_DIAMETER = 0.002  # m, 6 Fr


@pytest.fixture(scope='module')
def aorta():
    return load_scene('cranial_phantom')


@pytest.fixture(scope='module')
def aorta_pieces(aorta):
    return wall_pieces(aorta)


def straight_tube(radius=0.010, length=0.22):
    return scene_from_dict({'name': 'tube', 'vessels': [{'name': 'tube', 'start': [0, 0, 0],
                                                         'end': [0, 0, length], 'radius': radius}]})


def boxes(pieces):
    """Centres (n, 3), rotations (n, 3, 3) and half-extents (n, 3) of the pieces."""
    return (np.array([p.pos for p in pieces]), np.array([quaternion_matrix(p.quat) for p in pieces]),
            np.array([p.size for p in pieces]))


def contained(pieces, points):
    """Whether each point lies inside some piece."""
    centres, rotations, halves = boxes(pieces)
    reach = np.linalg.norm(halves, axis=1)
    inside = np.zeros(len(points), bool)
    for chunk in range(0, len(pieces), 64):   # the pieces come in runs that lie close together
        c, r, h = centres[chunk:chunk + 64], rotations[chunk:chunk + 64], halves[chunk:chunk + 64]
        near = np.nonzero(np.all((points > (c - reach[chunk:chunk + 64, None]).min(axis=0))
                                 & (points < (c + reach[chunk:chunk + 64, None]).max(axis=0)), axis=1))[0]
        local = np.einsum('nji,pnj->pni', r, points[near, None, :] - c[None])
        inside[near] |= np.any(np.all(np.abs(local) < h[None], axis=2), axis=1)
    return inside


def lumen_points(centre, axis, radius, s_values, count, rng, margin=5e-5):
    """Random points inside a tube's lumen, ``margin`` m clear of its surface."""
    reference = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(axis, reference)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    s = rng.uniform(*s_values, count)
    r = (radius - margin) * np.sqrt(rng.uniform(0, 1, count))
    phi = rng.uniform(0, 2 * math.pi, count)
    return (centre + s[:, None] * axis + (r * np.cos(phi))[:, None] * e1 + (r * np.sin(phi))[:, None] * e2)


def test_a_straight_vessel_is_rings_of_staves_whose_inner_faces_lie_on_the_lumen():
    settings = WallSettings()
    pieces = wall_pieces(straight_tube(), settings)
    assert len(pieces) == settings.staves * math.ceil(0.22 / settings.ring_length)
    assert {p.kind for p in pieces} == {'box'}
    centres, rotations, halves = boxes(pieces)
    inner_face = centres - rotations[:, :, 0] * halves[:, :1]
    np.testing.assert_allclose(np.hypot(inner_face[:, 0], inner_face[:, 1]), 0.010, atol=1e-9)
    np.testing.assert_allclose(halves[:, 0], settings.thickness / 2.0)
    # Measured in MuJoCo: every ray from the axis meets the wall between the inscribed and the corner radius.
    model, data = walls_model(pieces)
    geom = np.zeros(1, np.int32)
    hits = [mujoco.mj_ray(model, data, np.array([0, 0, z]), np.array([math.cos(a), math.sin(a), 0.0]), None,
                          True, -1, geom)
            for z in (0.031, 0.1, 0.2) for a in np.linspace(0, 2 * math.pi, 360, endpoint=False)]
    assert min(hits) == pytest.approx(0.010, abs=1e-4)
    assert max(hits) <= 0.010 / math.cos(math.pi / settings.staves) + 1e-6


def test_every_frame_is_right_handed_and_mujoco_reads_it_as_built(aorta_pieces):
    rotations = boxes(aorta_pieces)[1]
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm([p.quat for p in aorta_pieces], axis=1), 1.0, atol=1e-12)
    model, data = walls_model(aorta_pieces)
    np.testing.assert_allclose(data.geom_xmat.reshape(-1, 3, 3), rotations, atol=1e-7)
    np.testing.assert_allclose(data.geom_xpos, [p.pos for p in aorta_pieces], atol=1e-9)


def aorta_without_access():
    """The bundled aorta as a scene the catheter enters straight along catheter_base +z (no access)."""
    import yaml
    from catheter_common.config_files import config_file
    data = yaml.safe_load(config_file('catheter_navigation', 'scene_cranial_phantom.yaml').read_text())
    del data['access']
    return scene_from_dict(data)


@pytest.mark.parametrize('access', [True, False])
def test_no_piece_intrudes_into_a_lumen_nor_without_an_access_the_space_below_the_aorta(aorta, aorta_pieces,
                                                                                          access):
    # without an access the catheter comes in through the aorta's lower end: nothing stands before it;
    # with one (up the left iliac) the crotch between the iliacs is wall
    scene = aorta if access else aorta_without_access()
    pieces = aorta_pieces if access else wall_pieces(scene)
    rng = np.random.default_rng(7)
    aorta_vessel = scene.vessels[0]
    points = [lumen_points(aorta_vessel.start, aorta_vessel.axis, aorta_vessel.radius,
                           (0.0 if access else -0.03, 0.22), 6000, rng)]
    for branch in scene.branches:   # the whole branch, from the aorta's axis out through its ostium
        points.append(lumen_points(branch.origin, branch.direction, branch.radius,
                                   (0.0, branch.ostium + branch.length), 1500, rng))
        points.append(lumen_points(branch.origin, branch.direction, branch.radius,
                                   (branch.ostium - 0.006, branch.ostium + 0.006), 1500, rng))
    points = np.concatenate(points)
    assert not np.any(contained(pieces, points))
    assert np.all(wall_depths(scene, points) == 0.0)
    if not access:
        check_walls(scene, pieces, CATHETER_DIAMETER)


@pytest.mark.slow   # each builds a bundled scene's walls and rays them: 7-8 s
@pytest.mark.parametrize('name, access', [('aaa', None), ('aaa', 'aorta'), ('aaa_fevar', None),
                                          ('aaa_fevar', 'aorta')])
def test_the_bundled_curved_scenes_pass_the_gap_check_from_every_access(name, access):
    scene = load_scene(name, access)
    pieces = wall_pieces(scene)
    check_walls(scene, pieces, CATHETER_DIAMETER)
    walls = {p.wall for p in pieces}
    assert walls >= {lumen.name for lumen in scene_lumens(scene)} - {scene.access}
    assert ('aorta_access' in walls) == (access == 'aorta')


def test_the_bundled_scenes_pass_the_gap_check(aorta, aorta_pieces):
    # its cost at sim_node's start is make bench's (bench_physics: wall_check_cpu_s), not a timed assertion
    check_walls(aorta, aorta_pieces, CATHETER_DIAMETER)
    rings = load_scene('rings')
    check_walls(rings, wall_pieces(rings), CATHETER_DIAMETER)


def test_staves_left_out_make_a_gap_the_check_names(aorta, aorta_pieces):
    def in_the_hole(piece):
        x, y, z = piece.pos
        return piece.wall == 'aorta' and 0.074 < z < 0.086 and abs(math.atan2(y, x) - 1.0) < 0.4
    holed = [p for p in aorta_pieces if not in_the_hole(p)]
    assert len(holed) < len(aorta_pieces)
    with pytest.raises(ValueError, match=r'^aorta: gap of \d+\.\d mm at 8\d mm along it'):
        check_walls(aorta, holed, CATHETER_DIAMETER)


@pytest.mark.parametrize('target', ['left_renal', 'right_renal', 'superior_mesenteric'])
def test_a_ray_down_a_target_branch_from_the_aorta_axis_meets_no_wall(aorta, aorta_pieces, target):
    branch = next(b for b in aorta.branches if b.name == target)
    model, data = walls_model(aorta_pieces)
    geom = np.zeros(1, np.int32)
    for offset in (np.zeros(3), 0.5 * branch.radius * np.cross(branch.direction, [0, 0, 1.0])):
        hit = mujoco.mj_ray(model, data, branch.origin + offset, branch.direction, None, True, -1, geom)
        assert hit < 0 or hit > branch.ostium + branch.length


def test_ring_openings_stay_clear_and_the_annulus_is_solid():
    scene = load_scene('rings')
    pieces = wall_pieces(scene)
    assert len(pieces) == 24 * len(scene.rings)
    centres, rotations, halves = boxes(pieces)
    for ring in scene.rings:
        mine = np.array([p.wall == ring.name for p in pieces])
        inner_face = centres[mine] - rotations[mine, :, 0] * halves[mine, :1]
        np.testing.assert_allclose(np.linalg.norm(inner_face - ring.center, axis=1), ring.inner_radius, atol=1e-9)
    rng = np.random.default_rng(3)
    opening = np.concatenate([lumen_points(r.center - 0.002 * r.normal, r.normal, r.inner_radius, (0, 0.004),
                                           500, rng) for r in scene.rings])
    assert not np.any(contained(pieces, opening))
    with pytest.raises(ValueError, match=r'^ring_1: gap'):
        check_walls(scene, pieces[:20] + pieces[23:], CATHETER_DIAMETER)


def test_wall_depth_is_zero_in_the_lumens_and_open_space_and_grows_into_the_wall(aorta):
    assert wall_depth(aorta, [0.0, 0.0, 0.05]) == 0.0
    assert wall_depth(aorta, [0.0, 0.0, -0.04]) == 0.0             # where the catheter comes in
    assert wall_depth(aorta, [0.0, 0.0, 0.30]) == 0.0              # beyond the open top
    assert wall_depth(aorta, [0.0, 0.015, 0.05]) == pytest.approx(0.005)
    renal = next(b for b in aorta.branches if b.name == 'left_renal')
    assert wall_depth(aorta, renal.point(renal.ostium + 0.03)) == 0.0
    points = np.array([[0, 0, 0.05], [0.0, 0.015, 0.05], [0.012, 0, 0.2], [0, 0, -0.04]])
    np.testing.assert_allclose(wall_depths(aorta, points), [wall_depth(aorta, p) for p in points])
    np.testing.assert_allclose(wall_depths(aorta, points), [0.0, 0.005, 0.002, 0.0], atol=1e-12)
    assert np.all(wall_depths(load_scene('rings'), points) == 0.0)  # no tubes: nothing is a wall


def test_the_same_scene_gives_the_same_pieces_and_the_geoms_are_named_and_set_as_asked(aorta, aorta_pieces):
    assert wall_pieces(aorta) == aorta_pieces
    spec = mujoco.MjSpec()
    geoms = add_wall_geoms(spec.worldbody, aorta_pieces[:3] + aorta_pieces[-2:], contype=1, conaffinity=2)
    model = spec.compile()
    assert len(geoms) == model.ngeom == 5
    assert list(model.geom_contype) == [1] * 5 and list(model.geom_conaffinity) == [2] * 5
    names = [model.geom(geom.id).name for geom in geoms]
    assert names[:3] == ['wall:aorta:0', 'wall:aorta:1', 'wall:aorta:2']
    assert names[3:] == ['wall:right_iliac:0', 'wall:right_iliac:1']

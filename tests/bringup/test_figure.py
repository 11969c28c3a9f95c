"""The demo's figure and summary from recorded sessions, kinematic and physical (no graph)."""

import io
import math

import matplotlib.image
import numpy as np
import pytest

from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default
from catheter_msgs.msg import TaskProgress
from catheter_navigation.planning import plan_branch_entry
from catheter_navigation.vessel_map import load_scene
from catheter_bringup.demo import keep_sampled, summary_table
from catheter_bringup.figure import lumen_outline, save_figure, snapshots
from catheter_bringup.graph import StatusLine
from tests.console.curved_scene import curved_scene


@pytest.fixture(scope='module')
def session():
    """A scripted bend into the left renal: catheter_state samples and the backbones and contacts
    the physics would have published for it."""
    scene = load_scene('cranial_phantom')
    model = CatheterModel(default())
    q, insertion = plan_branch_entry(model, scene, scene.branches[0])
    samples = [(0.5 * k, q * k / 10, insertion * k / 10) for k in range(11)]   # (s, rad, m)
    backbones = [(t, model.backbone_points(qk, 12, ins)) for t, qk, ins in samples]
    contacts = [(2.0, 0.0095, 0.0, 0.09, 0.3), (3.0, 0.010, 0.001, 0.10, 1.2)]   # (s, x, y, z m, N)
    return scene, samples, backbones, contacts


def png_rows(path):
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    return matplotlib.image.imread(path).shape[0]


def test_the_kinematic_and_the_physical_figures_are_written(tmp_path, session):
    scene, samples, backbones, contacts = session
    save_figure(tmp_path / 'kinematic.png', scene, samples, {'left_renal'})
    save_figure(tmp_path / 'physical.png', scene, samples, {'left_renal'}, backbones, contacts)
    save_figure(tmp_path / 'empty.png', load_scene('rings'), [], (), [], [])
    assert png_rows(tmp_path / 'kinematic.png') > 100
    assert png_rows(tmp_path / 'physical.png') > 100
    assert png_rows(tmp_path / 'empty.png') > 100


def test_snapshots_take_one_every_period_and_the_last(session):
    _, samples, backbones, _ = session
    chosen = snapshots(backbones, period=2.0)
    assert len(chosen) == 4 and chosen[-1][0] is backbones[-1][1]   # at 0, 2, 4 s and the final pose
    assert [len(c) for c in snapshots(samples)] == [2] * 4


def test_a_tube_outline_is_its_two_walls_a_radius_either_side_of_its_axis():
    walls = lumen_outline([[0.0, 5.0, 0.0, 0.002], [0.03, 5.0, 0.04, 0.002]], h=0)   # seen in x-z; y ignored
    axis = np.array([0.6, 0.8])
    for wall, side in zip(walls, (1, -1)):
        np.testing.assert_allclose(wall[1] - wall[0], [0.03, 0.04])
        assert axis[0] * wall[0][1] - axis[1] * wall[0][0] == pytest.approx(side * 0.002)   # signed distance
    assert lumen_outline([[0, 0, 0.1, 0.002], [0, 0.05, 0.1, 0.002]], h=0) is None   # end-on in x-z


def test_a_curved_lumen_s_walls_follow_its_projected_centreline_at_the_local_radius():
    z = np.linspace(0.0, 0.2, 41)
    rows = np.column_stack([0.03 * np.sin(np.pi * z / 0.2), 0.01 * z, z, 0.008 + 0.01 * np.sin(np.pi * z / 0.2)])
    for h in (0, 1):
        walls = lumen_outline(rows, h)
        flat = rows[:, [h, 2]]
        for wall in walls:
            distance = np.linalg.norm(wall - flat, axis=1)
            np.testing.assert_allclose(distance, rows[:, 3])
        # square to the projected centreline: each wall point's offset is across the local chord
        chords = flat[2:] - flat[:-2]
        offsets = walls[0][1:-1] - flat[1:-1]
        assert np.abs(np.sum(chords * offsets, axis=1)).max() < 1e-12


def test_the_figure_of_a_curved_scene_with_a_graft_is_written(tmp_path, session):
    _, samples, backbones, contacts = session
    save_figure(tmp_path / 'curved.png', curved_scene(), samples, {'left_renal'}, backbones, contacts)
    save_figure(tmp_path / 'curved_kinematic.png', curved_scene(), samples, {'left_renal'})
    save_figure(tmp_path / 'from_above.png', curved_scene(access='aorta'), samples, {'left_renal'}, backbones, contacts)
    for name in ('curved', 'curved_kinematic', 'from_above'):
        assert png_rows(tmp_path / f'{name}.png') > 100


def test_samples_stay_a_period_apart_and_the_newest_is_kept():
    kept = []
    for t in np.arange(0.0, 1.0, 0.01):
        keep_sampled(kept, (float(t), 'pose'), period=0.1)
    times = [t for t, _ in kept]
    assert np.all(np.diff(times[:-1]) >= 0.1 - 1e-9) and times[-1] == pytest.approx(0.99)


def progress(physical):
    return TaskProgress(scene='cranial_phantom', targets=['left_renal', 'right_renal', 'superior_mesenteric'],
                        reached=[True, False, False], reached_after=[3.2, math.nan, math.nan],
                        max_wall_force=[0.45, 0.1, 0.1] if physical else [0.0] * 3,
                        max_penetration=[0.0003, 0.0, 0.0] if physical else [0.0] * 3, physical=physical)


def test_the_summary_adds_wall_force_and_depth_for_a_physical_session():
    scene = load_scene('cranial_phantom')
    kinematic = summary_table(progress(False), scene).splitlines()
    assert kinematic[0].split() == ['target', 'reached', 'after', '(s)']
    physical = summary_table(progress(True), scene).splitlines()
    assert physical[0].split()[-4:] == ['wall', '(N)', 'depth', '(mm)']
    assert physical[1].split() == ['left_renal', 'yes', '3.2', '0.45', '0.30']
    assert summary_table(None, scene).splitlines()[1].split() == ['left_renal', 'NO', 'nan']


def test_the_status_line_shows_the_real_time_factor_when_known():
    out = io.StringIO()
    line = StatusLine(out)
    line.show(10.0, None, None, real_time_factor=2.34)
    line.show(20.0, None, None)
    first, second = out.getvalue().splitlines()
    assert first.endswith('rtf 2.3x') and 'rtf' not in second

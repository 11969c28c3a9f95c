"""The TF tree of the catheter (catheter_kinematics.frames, no ROS)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from catheter_common.names import FRAME_BASE, FRAME_INSERTION, FRAME_TIP, segment_tip_frame
from catheter_kinematics import robot as robot_module
from catheter_kinematics.frames import FrameTree, frame_chain
from catheter_kinematics.model import CatheterModel

SEGMENT_COUNTS = [1, 2, 3, 4]


def _model(n_segments):
    """A catheter of ``n_segments`` (the default one for 2), offsets differing per segment."""
    if n_segments == 2:
        return CatheterModel(robot_module.default())
    return CatheterModel(robot_module.from_dict({
        'segment_lengths': [0.07 - 0.01 * k for k in range(n_segments)],
        'segment_offsets': [0.3 * k for k in range(n_segments)],
        'pitch_radii': 0.00078, 'bend_limits': [0.6] * n_segments,
        'actuator_names': [f'rack_{i + 1}' for i in range(2 * n_segments)],
        'actuator_segments': [k + 1 for k in range(n_segments) for _ in range(2)],
        'actuator_angles': [0.0, math.pi / 2] * n_segments,
        'actuator_directions': 1, 'transmission_gains': 1.0, 'backlash': 0.0,
        'rack_travel': 0.03, 'rack_speed_limit': 0.001}))


MODELS = {n: _model(n) for n in SEGMENT_COUNTS}


def _within_bend_limits(model, radii, angles):
    """q with |b_i| = radii_i * max_bend_i (radii in [0, 1]) in the planes ``angles``."""
    radii = np.asarray(radii) * model.max_bend
    return np.column_stack([radii * np.cos(angles), radii * np.sin(angles)]).ravel()


def _random_configuration(model, rng):
    n = model.n_segments
    return _within_bend_limits(model, rng.uniform(0, 1, n), rng.uniform(-math.pi, math.pi, n))


def _matrix(translation, rotation):
    """4x4 of a translation (m) and a unit quaternion (x, y, z, w), as a TF consumer builds it."""
    x, y, z, w = rotation
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    T[:3, 3] = translation
    return T


def _composed(links, from_numbers=True):
    T = np.eye(4)
    for link in links:
        T = T @ (_matrix(link.translation, link.rotation) if from_numbers else link.transform)
    return T


def _check_chain(model, links, has_stage):
    n = model.n_segments
    tips = [segment_tip_frame(k + 1) for k in range(n)]
    parents = ([FRAME_BASE, FRAME_INSERTION] if has_stage else [FRAME_BASE]) + tips
    children = ([FRAME_INSERTION] if has_stage else []) + tips + [FRAME_TIP]
    assert [link.parent for link in links] == parents
    assert [link.child for link in links] == children
    for link in links:
        assert math.isclose(np.linalg.norm(link.rotation), 1.0, abs_tol=1e-15)
        assert link.rotation[3] >= 0.0
        np.testing.assert_allclose(_matrix(link.translation, link.rotation), link.transform, atol=1e-15)


@pytest.mark.parametrize('n_segments', SEGMENT_COUNTS)
@pytest.mark.parametrize('has_stage', [False, True], ids=['no stage', 'stage'])
def test_the_chain_composes_to_the_tip_pose(n_segments, has_stage):
    model = MODELS[n_segments]
    tree = FrameTree(model, has_stage=has_stage)
    rng = np.random.default_rng(20 + n_segments)
    for _ in range(50):
        q = _random_configuration(model, rng)
        insertion = rng.uniform(-0.05, 0.30) if has_stage else 0.0
        links = tree.links(q, insertion)
        _check_chain(model, links, has_stage)
        tip = model.tip_pose(q, insertion)
        np.testing.assert_allclose(_composed(links, from_numbers=False), tip, atol=1e-15)
        np.testing.assert_allclose(_composed(links), tip, atol=1e-15)


@pytest.mark.parametrize('n_segments', SEGMENT_COUNTS)
def test_each_link_is_relative_to_its_parent_in_the_models_frames(n_segments):
    model = MODELS[n_segments]
    rng = np.random.default_rng(40 + n_segments)
    q, insertion = _random_configuration(model, rng), 0.12
    frames = model.forward_kinematics(q, insertion)
    links = FrameTree(model, has_stage=True).links(q, insertion)
    # catheter_insertion is frames[0]; catheter_segment_k_tip is frames[k]
    np.testing.assert_allclose(links[0].transform, frames[0], atol=1e-15)
    for k in range(1, n_segments + 1):
        np.testing.assert_allclose(links[k].transform, np.linalg.inv(frames[k - 1]) @ frames[k],
                                   atol=1e-14)
    absolute = np.eye(4)
    for k, link in enumerate(links[:-1]):
        absolute = absolute @ link.transform
        np.testing.assert_allclose(absolute, frames[k], atol=1e-15)
    # catheter_tip: the last tip frame turned back by the offsets, about its z
    angle = -float(np.sum(model.offsets))
    assert links[-1].translation == (0.0, 0.0, 0.0)
    np.testing.assert_allclose(links[-1].rotation, (0, 0, math.sin(angle / 2), math.cos(angle / 2)),
                               atol=1e-15)


@pytest.mark.parametrize('n_segments', SEGMENT_COUNTS)
@pytest.mark.parametrize('has_stage', [False, True], ids=['no stage', 'stage'])
def test_the_straight_pose_is_exact(n_segments, has_stage):
    model = MODELS[n_segments]
    insertion = 0.1 if has_stage else 0.0
    links = FrameTree(model, has_stage=has_stage).links(np.zeros(model.n_dof), insertion)
    segments = links[1:-1] if has_stage else links[:-1]
    if has_stage:
        assert links[0].translation == (0.0, 0.0, 0.1)
        assert links[0].rotation == (0.0, 0.0, 0.0, 1.0)
    for k, link in enumerate(segments):
        # along z by the segment length, turned only about z by the offset
        assert link.translation == (0.0, 0.0, model.lengths[k])
        offset = model.offsets[k]
        assert link.rotation[:2] == (0.0, 0.0)
        assert link.rotation[2:] == pytest.approx((math.sin(offset / 2), math.cos(offset / 2)), abs=1e-15)
    tip = _composed(links)
    np.testing.assert_allclose(tip[:3, :3], np.eye(3), atol=1e-15)
    np.testing.assert_allclose(tip[:3, 3], [0, 0, insertion + sum(model.lengths)], atol=1e-15)


def test_without_a_stage_an_insertion_still_composes_and_frame_chain_is_the_tree():
    model = MODELS[2]
    q = np.array([0.2, -0.1, 0.05, 0.3])
    links = frame_chain(model, q, 0.04)
    assert links[0].parent == FRAME_BASE and links[0].child == segment_tip_frame(1)
    np.testing.assert_allclose(_composed(links), model.tip_pose(q, 0.04), atol=1e-15)
    assert [link.child for link in frame_chain(model, q, 0.04, has_stage=True)][0] == FRAME_INSERTION


def test_a_configuration_of_the_wrong_length_is_refused():
    with pytest.raises(ValueError, match='expected 4 values'):
        FrameTree(MODELS[2]).links(np.zeros(3))


@settings(max_examples=200, deadline=None)
@given(n_segments=st.sampled_from(SEGMENT_COUNTS), has_stage=st.booleans(),
       radii=st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4),
       angles=st.lists(st.floats(-math.pi, math.pi), min_size=4, max_size=4),
       insertion=st.floats(-0.05, 0.30))
def test_property_any_configuration_within_the_bend_limits_composes(n_segments, has_stage, radii,
                                                                    angles, insertion):
    model = MODELS[n_segments]
    q = _within_bend_limits(model, radii[:n_segments], angles[:n_segments])
    insertion = insertion if has_stage else 0.0
    links = FrameTree(model, has_stage=has_stage).links(q, insertion)
    _check_chain(model, links, has_stage)
    np.testing.assert_allclose(_composed(links), model.tip_pose(q, insertion), atol=1e-14)

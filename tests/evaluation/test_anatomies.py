"""The evaluation's generated anatomies (catheter_evaluation.anatomies): the families' draws within their ranges,
deterministic per seed, and every map loading with the map model, its measured angles the drawn ones.

Seeds used here (1, 7, 12345 and hypothesis's) are not the evaluation's default (2026), but by chance.
"""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from catheter_navigation.vessel_map import scene_from_dict
from catheter_evaluation import anatomies, shapes
from catheter_evaluation.runner import shaft_length_for

SEEDS = (1, 7, 12345)
TOLERANCE = math.radians(anatomies.MEASURED_ANGLE_TOLERANCE_DEG)
seeds = st.integers(min_value=0, max_value=2 ** 32 - 1).filter(lambda s: s != anatomies.DEFAULT_SEED)


def test_the_default_seed_is_none_of_the_tests():
    assert anatomies.DEFAULT_SEED not in SEEDS


@settings(max_examples=40, deadline=None)
@given(seed=seeds, index=st.integers(min_value=0, max_value=999), family=st.sampled_from(anatomies.FAMILIES))
def test_every_draw_is_within_its_familys_ranges_and_the_same_again(seed, index, family):
    params = anatomies.parameters(seed, index, family)
    assert anatomies.within_ranges(params) == []
    assert params == anatomies.parameters(seed, index, family)
    assert json.loads(json.dumps(params)) == params   # results.json holds it as it is


@settings(max_examples=4, deadline=None)
@given(seed=seeds, index=st.integers(min_value=0, max_value=999), family=st.sampled_from(anatomies.FAMILIES))
def test_the_same_seed_gives_the_same_map(seed, index, family):
    assert anatomies.scene_dict(anatomies.parameters(seed, index, family)) == \
        anatomies.scene_dict(anatomies.parameters(seed, index, family))


def test_another_index_seed_or_family_gives_another_map():
    drawn = [json.dumps(anatomies.parameters(s, i, f)['branches'], sort_keys=True)
             for s in SEEDS for i in range(10) for f in anatomies.FAMILIES]
    assert len(set(drawn)) == len(drawn)


def test_the_draws_are_the_same_on_every_machine():
    """A fixed anatomy's numbers (PCG64 through a SeedSequence of [seed, index] is platform-independent)."""
    params = anatomies.parameters(1, 0)
    rng = np.random.default_rng([1, 0])
    assert params['aorta_radius'] == round(float(rng.uniform(0.008, 0.014)), 4)
    assert params['branches']['left_renal']['distal_angle_deg'] == round(float(rng.uniform(60.0, 100.0)), 1)
    aaa = anatomies.parameters(1, 0, 'aaa')
    rng = np.random.default_rng([1, 0, 1])
    assert aaa['suprarenal_radius'] == round(float(rng.uniform(0.0085, 0.0115)), 4)


def test_an_unknown_family_is_refused_by_name():
    with pytest.raises(ValueError, match="family: 'tortuous' is not one of"):
        anatomies.parameters(1, 0, 'tortuous')


def test_the_normal_ranges_are_the_literatures_caudal_angles_and_covered():
    ranges = anatomies.RANGES
    assert ranges is anatomies.FAMILY_RANGES['normal']
    assert ranges['distal_angle_deg']['left_renal'] == (60.0, 100.0)
    assert ranges['distal_angle_deg']['superior_mesenteric'] == (30.0, 70.0)
    assert ranges['distal_angle_deg']['inferior_mesenteric'] == (20.0, 60.0)
    params = [anatomies.parameters(SEEDS[0], i) for i in range(200)]
    renal = [p['branches']['left_renal']['distal_angle_deg'] for p in params]
    assert min(renal) < 63.0 and max(renal) > 97.0
    radii = [p['aorta_radius'] for p in params]
    assert min(radii) < 0.0085 and max(radii) > 0.0135


def test_the_aneurysm_families_sac_and_neck():
    for family, neck in (('aaa', (0.010, 0.025)), ('fevar', (0.004, 0.015))):
        assert anatomies.FAMILY_RANGES[family]['neck_length'] == neck
        for i in range(60):
            p = anatomies.parameters(SEEDS[1], i, family)
            assert 0.050 <= 2 * p['sac_radius'] <= 0.070 and 0.060 <= p['sac_length'] <= 0.100
            h = anatomies.heights(p)
            # the IMA leaves the sac; the renals above the neck, the SMA and the celiac above them
            assert h['sac_bottom'] < h['inferior_mesenteric'] < h['sac_top']
            assert math.isclose(h['lowest_renal'] - h['sac_top'], p['neck_length'], abs_tol=1e-12)
            assert max(h['left_renal'], h['right_renal']) < h['superior_mesenteric'] < h['celiac_trunk'] < h['top']


def _loaded(family, seed, index, access=None):
    params = anatomies.parameters(seed, index, family)
    data = anatomies.scene_dict(params)
    return params, data, scene_from_dict(data, access=access)


def _check_measured(params, data, scene):
    """The map model's measured distal angles are the drawn ones, within the family's ranges."""
    ranges = anatomies.FAMILY_RANGES[params['family']]['distal_angle_deg']
    by = {b.name: b for b in scene.branches}
    for name, drawn in params['branches'].items():
        angle = by[name].distal_angle
        assert abs(angle - math.radians(drawn['distal_angle_deg'])) <= TOLERANCE, name
        low, high = ranges[name]
        assert math.radians(low) - TOLERANCE <= angle <= math.radians(high) + TOLERANCE, name
    for entry in list(data['vessels']) + list(data['branches']) + list(data.get('grafts', [])):
        if 'centreline' in entry:
            assert shapes.line(entry['centreline']).first_fold() is None, entry['name']


@pytest.mark.parametrize('family', anatomies.FAMILIES)
def test_every_familys_maps_load_and_measure_as_drawn(family):
    for seed in SEEDS[:2]:
        for index in range(3):
            params, data, scene = _loaded(family, seed, index)
            _check_measured(params, data, scene)
            groin = anatomies.INSERTION_LIMITS if family == 'normal' else anatomies.AAA_INSERTION_LIMITS
            assert scene.access == 'left_iliac' and scene.insertion_limits == groin
            assert scene.targets == list(anatomies.FAMILY_TARGETS[family])
            by = {b.name: b for b in scene.branches}
            # LPS: the left renal towards +x, the right towards -x, the SMA anterior (-y)
            assert by['left_renal'].direction[0] > 0 and by['right_renal'].direction[0] < 0
            assert by['superior_mesenteric'].direction[1] < 0


def test_the_renals_curve_caudally_past_their_ostium():
    for family in anatomies.FAMILIES:
        _, _, scene = _loaded(family, SEEDS[2], 0)
        for name in ('left_renal', 'right_renal'):
            b = next(b for b in scene.branches if b.name == name)
            far = b.centreline.tangent_at(b.centreline.length)
            assert far[2] < b.direction[2] - 0.1, (family, name)   # heading further down at its far end


@pytest.mark.parametrize('family', ('aaa', 'fevar'))
def test_the_aneurysm_maps_allow_the_groin_and_from_above(family):
    params, data, scene = _loaded(family, SEEDS[0], 2, access='aorta')
    assert [a.name for a in scene.accesses] == ['left_iliac', 'aorta']
    assert scene.access_from_above and scene.access == 'aorta'
    by = {b.name: b for b in scene.branches}
    # from above the tip turns by the distal angle itself
    assert all(math.isclose(b.turn, b.distal_angle) for b in scene.branches)
    _check_measured(params, data, scene)
    assert by['inferior_mesenteric'].target is (family == 'aaa')


def test_the_fenestrated_family_has_a_graft_with_the_targets_fenestrations():
    for index in range(4):
        params, _, scene = _loaded('fevar', SEEDS[1], index)
        graft, = scene.grafts
        holes = {f.target: f for f in graft.fenestrations}
        assert set(holes) == {'left_renal', 'right_renal', 'superior_mesenteric'}
        assert holes['superior_mesenteric'].radius == 0.004
        assert all(holes[n].radius in (0.003, 0.004) for n in ('left_renal', 'right_renal'))
        # 10-20 % over the neck where it seals; the IMA is covered and no target
        assert math.isclose(float(np.max(graft.centreline.radii)),
                            (1 + params['graft_oversize']) * params['neck_radius'], rel_tol=1e-3)
        assert 'inferior_mesenteric' not in scene.targets


def test_the_iliacs_bifurcation_angle_is_the_drawn_one():
    """Between the two common iliacs' first 10 mm from the bifurcation (before they curve)."""
    for index in range(10):
        params = anatomies.parameters(SEEDS[0], index, 'aaa')
        data = anatomies.scene_dict(params)
        rows = {b['name']: b['centreline'] for b in data['branches']}
        chords = [shapes.unit(shapes.line(rows[n]).at(0.010)) for n in ('left_iliac', 'right_iliac')]
        angle = math.degrees(math.acos(float(np.dot(*chords))))
        assert abs(angle - params['bifurcation_angle_deg']) < 0.2
        assert 24.0 - 0.2 <= angle <= 46.0 + 0.2


def test_the_evaluations_shaft_reaches_every_normal_map():
    """The physics' check of the shaft against the insertion limits passes with the evaluation's shaft."""
    import dataclasses
    from catheter_kinematics.robot import default
    from catheter_sim.physics.properties import load_properties
    from catheter_sim.physics.simulation import access_path
    properties = load_properties(default().n_segments)
    for index in range(20):
        scene = anatomies.generate(SEEDS[2], index)
        length = shaft_length_for(scene, properties)
        assert properties.shaft_length <= length <= properties.shaft_length + 0.03
        access_path(scene, dataclasses.replace(properties, shaft_length=length))

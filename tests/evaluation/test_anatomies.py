"""The evaluation's generated anatomies (catheter_evaluation.anatomies) and the shaft each needs, without physics.

Seeds used here (1, 7, 12345) are not the evaluation's default (2026).
"""

import json
import math

import numpy as np
import pytest

from catheter_navigation.vessel_map import scene_from_dict
from catheter_evaluation import anatomies
from catheter_evaluation.runner import shaft_length_for

SEEDS = (1, 7, 12345)


def test_the_default_seed_is_none_of_the_tests():
    assert anatomies.DEFAULT_SEED not in SEEDS


def test_the_same_seed_and_index_give_the_same_map():
    for seed in SEEDS:
        for index in (0, 3, 41):
            assert anatomies.scene_dict(anatomies.parameters(seed, index)) == \
                anatomies.scene_dict(anatomies.parameters(seed, index))
            a, b = anatomies.generate(seed, index), anatomies.generate(seed, index)
            for x, y in zip(a.branches, b.branches):
                assert x.name == y.name and np.array_equal(x.origin, y.origin) \
                    and np.array_equal(x.direction, y.direction) and x.radius == y.radius


def test_another_index_or_seed_gives_another_map():
    base = anatomies.parameters(1, 0)
    others = [anatomies.parameters(1, 1), anatomies.parameters(7, 0), anatomies.parameters(12345, 0)]
    for other in others:
        assert other['aorta_radius'] != base['aorta_radius'] or other['branches'] != base['branches']
    # nor is any of them another's
    drawn = [json.dumps(anatomies.parameters(s, i)['branches'], sort_keys=True) for s in SEEDS for i in range(20)]
    assert len(set(drawn)) == len(drawn)


def test_the_draws_are_the_same_on_every_machine():
    """A fixed anatomy's numbers (PCG64 through a SeedSequence of [seed, index] is platform-independent)."""
    params = anatomies.parameters(1, 0)
    rng = np.random.default_rng([1, 0])
    assert params['aorta_radius'] == round(float(rng.uniform(0.008, 0.014)), 4)
    assert params['branches']['left_renal']['take_off_angle_deg'] == round(float(rng.uniform(45.0, 100.0)), 1)


@pytest.mark.parametrize('seed', SEEDS)
def test_every_parameter_is_within_its_documented_range(seed):
    for index in range(200 if seed == SEEDS[0] else 70):
        params = anatomies.parameters(seed, index)
        assert anatomies.within_ranges(params) == [], (seed, index)
        b = params['branches']
        assert 0.008 <= params['aorta_radius'] <= 0.014
        for name in ('left_renal', 'right_renal'):
            assert 45.0 <= b[name]['take_off_angle_deg'] <= 100.0
        assert 30.0 <= b['superior_mesenteric']['take_off_angle_deg'] <= 70.0
        assert 30.0 <= b['inferior_mesenteric']['take_off_angle_deg'] <= 60.0
        assert 0.030 <= b['inferior_mesenteric']['height'] <= 0.060
        assert 0.090 <= b['right_renal']['height'] <= 0.115
        assert 0.100 <= b['left_renal']['height'] <= 0.125
        rise = b['superior_mesenteric']['height'] - max(b['left_renal']['height'], b['right_renal']['height'])
        assert 0.005 - 1e-9 <= rise <= 0.020 + 1e-9
        # the straight tip at the stage's far end (0.13 + 0.12 m) is well past the SMA
        assert b['superior_mesenteric']['height'] < 0.25 - 0.05
        for name, nominal in anatomies.NOMINAL_AZIMUTH_DEG.items():
            assert abs(b[name]['azimuth_deg'] - nominal) <= 25.0
            assert 0.002 <= b[name]['radius'] <= 0.004
            assert 0.060 <= b[name]['length'] <= 0.080


def test_the_ranges_are_covered():
    """Over 200 anatomies each range is used from near one end to near the other."""
    params = [anatomies.parameters(SEEDS[0], i) for i in range(200)]
    radii = [p['aorta_radius'] for p in params]
    assert min(radii) < 0.0085 and max(radii) > 0.0135
    renal = [p['branches']['left_renal']['take_off_angle_deg'] for p in params]
    assert min(renal) < 50.0 and max(renal) > 95.0


def test_every_map_loads_as_the_bundled_aorta_does():
    for index in range(200):
        data = anatomies.scene_dict(anatomies.parameters(SEEDS[1], index))
        scene = scene_from_dict(data)
        assert scene.access == 'left_iliac' and scene.insertion_limits == (-0.09, 0.13)
        assert [b.name for b in scene.branches if b.target] == list(anatomies.TARGETS)
        assert scene.targets == list(anatomies.TARGETS)
        aorta, = scene.vessels
        assert np.allclose(aorta.start, 0.0) and np.allclose(aorta.axis, [0, 0, 1])
        assert {b.name for b in scene.branches if not b.target} == {'left_iliac', 'right_iliac'}
        for b in scene.branches:
            if b.target:
                # the azimuth from +x about +z: left renal towards +x, right towards -x, SMA anterior (-y, LPS)
                assert math.isclose(b.direction[2], math.cos(b.turn), abs_tol=1e-12)
        by = {b.name: b for b in scene.branches}
        assert by['left_renal'].direction[0] > 0 and by['right_renal'].direction[0] < 0
        assert by['superior_mesenteric'].direction[1] < 0


def test_the_evaluations_shaft_reaches_every_map():
    """The physics' check of the shaft against the insertion limits passes with the evaluation's shaft."""
    import dataclasses
    from catheter_kinematics.robot import default
    from catheter_sim.physics.properties import load_properties
    from catheter_sim.physics.simulation import access_path
    properties = load_properties(default().n_segments)
    for index in range(40):
        scene = anatomies.generate(SEEDS[2], index)
        length = shaft_length_for(scene, properties)
        assert properties.shaft_length <= length <= properties.shaft_length + 0.03
        access_path(scene, dataclasses.replace(properties, shaft_length=length))

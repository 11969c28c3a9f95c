"""Seeded random aortic anatomies for the evaluation (``make eval``), as vessel maps. No rclpy.

Each anatomy is a dict in the format of catheter_navigation's
``config/scene_aorta.yaml`` (built into a validated Scene by
``scene_from_dict``): the abdominal aorta along catheter_base +z from the
iliac bifurcation (z = 0) to 220 mm, the catheter coming up the left iliac
(``access: left_iliac``), the stage's ``insertion_limits`` [-0.09, 0.13] m
and both iliacs as in the bundled map (140 deg from cranial, 5 mm radius,
100 mm long). What varies, drawn uniformly from the ranges of ``RANGES``:

- the aorta's radius: 8-14 mm (an adult abdominal aorta 16-28 mm wide);
- the four target branches, in the order they are cannulated: the left
  renal, the right renal, the superior mesenteric (SMA) and the inferior
  mesenteric (IMA) arteries, each with
  - its take-off angle (from cranial, the turn the tip must make):
    renals 45-100 deg, SMA 30-70 deg, IMA 30-60 deg (the bends turn
    74 deg at their limits: a steep renal may be out of the navigator's
    reach, and it then says so);
  - its height of origin on the aorta's axis above the bifurcation: right
    renal 90-115 mm, left renal 100-125 mm (drawn independently: either may
    be the higher one), SMA 5-20 mm above the higher renal (so at most
    145 mm: the straight tip at the stage's far end is at 0.13 + 0.12 =
    250 mm, well past it), IMA 30-60 mm;
  - its azimuth about the aorta from +x (the patient's left; +y anterior)
    within +-25 deg of nominal: left renal 0, right renal 180, SMA 90,
    IMA 70 deg;
  - its radius 2-4 mm and modelled length 60-80 mm.

Values are rounded to 0.1 mm and 0.1 deg (the ranges' ends are on that
grid, so rounding keeps every value within its range).

``generate(seed, index)`` is deterministic: a numpy Generator seeded from
both (``numpy.random.default_rng([seed, index])``, PCG64 through a
SeedSequence, the same on every machine and numpy version that keeps
that stream), draws in a fixed order. The evaluation's default seed is
``DEFAULT_SEED`` (2026); the tests use other seeds, and neither the bundled
maps nor the tests' maps are produced here.
"""

import copy
import math

import numpy as np

from catheter_navigation.vessel_map import scene_from_dict

DEFAULT_SEED = 2026           # make eval's; the tests use other seeds

AORTA_LENGTH = 0.22           # m, from the bifurcation
INSERTION_LIMITS = (-0.09, 0.13)   # m: the bundled map's stage travel
ACCESS = 'left_iliac'
HEADING_TOLERANCE_DEG = 20.0
ILIACS = ({'name': 'left_iliac', 'parent': 'aorta', 'height': 0.0, 'azimuth_deg': 0.0,
           'distal_angle_deg': 40.5, 'radius': 0.005, 'length': 0.10, 'target': False},
          {'name': 'right_iliac', 'parent': 'aorta', 'height': 0.0, 'azimuth_deg': 180.0,
           'distal_angle_deg': 40.5, 'radius': 0.005, 'length': 0.10, 'target': False})

# The target branches in the order the evaluation cannulates them, and their nominal azimuths (deg).
TARGETS = ('left_renal', 'right_renal', 'superior_mesenteric', 'inferior_mesenteric')
BRANCH_TYPES = {'left_renal': 'renal', 'right_renal': 'renal',
                'superior_mesenteric': 'SMA', 'inferior_mesenteric': 'IMA'}
NOMINAL_AZIMUTH_DEG = {'left_renal': 0.0, 'right_renal': 180.0, 'superior_mesenteric': 90.0,
                       'inferior_mesenteric': 70.0}
AZIMUTH_SPREAD_DEG = 25.0

# (low, high) of every drawn parameter; lengths in m, angles in deg. The SMA's height is
# drawn as its rise above the higher renal ('sma_above_renal').
RANGES = {
    'aorta_radius': (0.008, 0.014),
    'take_off_angle_deg': {'left_renal': (45.0, 100.0), 'right_renal': (45.0, 100.0),
                           'superior_mesenteric': (30.0, 70.0), 'inferior_mesenteric': (30.0, 60.0)},
    'height': {'right_renal': (0.090, 0.115), 'left_renal': (0.100, 0.125),
               'inferior_mesenteric': (0.030, 0.060)},
    'sma_above_renal': (0.005, 0.020),
    'azimuth_deg': {name: (nominal - AZIMUTH_SPREAD_DEG, nominal + AZIMUTH_SPREAD_DEG)
                    for name, nominal in NOMINAL_AZIMUTH_DEG.items()},
    'radius': (0.002, 0.004),
    'length': (0.060, 0.080),
}


def _draw(rng, bounds, decimals):
    low, high = bounds
    return round(float(rng.uniform(low, high)), decimals)


def parameters(seed, index):
    """The drawn parameters of anatomy ``index`` of ``seed``: {'aorta_radius': m, 'branches': {name: {...}}}.

    Each branch: height (m), azimuth_deg, take_off_angle_deg, radius (m), length (m).
    """
    rng = np.random.default_rng([int(seed), int(index)])
    aorta_radius = _draw(rng, RANGES['aorta_radius'], 4)
    branches = {}
    for name in TARGETS:   # a fixed order of draws
        branches[name] = {
            'take_off_angle_deg': _draw(rng, RANGES['take_off_angle_deg'][name], 1),
            'azimuth_deg': _draw(rng, RANGES['azimuth_deg'][name], 1),
            'radius': _draw(rng, RANGES['radius'], 4),
            'length': _draw(rng, RANGES['length'], 4),
        }
    for name in ('right_renal', 'left_renal', 'inferior_mesenteric'):
        branches[name]['height'] = _draw(rng, RANGES['height'][name], 4)
    higher_renal = max(branches['left_renal']['height'], branches['right_renal']['height'])
    branches['superior_mesenteric']['height'] = round(higher_renal + _draw(rng, RANGES['sma_above_renal'], 4), 4)
    return {'seed': int(seed), 'index': int(index), 'aorta_radius': aorta_radius,
            'branches': {name: branches[name] for name in TARGETS}}


def scene_dict(params):
    """The vessel map (scene_aorta.yaml's format, as a dict) of ``parameters(...)``."""
    name = f'aorta_s{params["seed"]}_{params["index"]:03d}'
    # the drawn take-off angle is from cranial, the file's distal angle from caudal; the drawn azimuth
    # has +90 deg anterior, the file's frame (LPS) -y
    branches = [{'name': name_, 'parent': 'aorta', 'height': b['height'], 'azimuth_deg': -b['azimuth_deg'],
                 'distal_angle_deg': round(180.0 - b['take_off_angle_deg'], 1), 'radius': b['radius'],
                 'length': b['length'], 'target': True}
                for name_, b in params['branches'].items()]
    return {'name': name,
            'description': f'Generated abdominal aorta (seed {params["seed"]}, index {params["index"]})',
            'heading_tolerance_deg': HEADING_TOLERANCE_DEG,
            'insertion_limits': list(INSERTION_LIMITS),
            'access': ACCESS,
            'vessels': [{'name': 'aorta', 'start': [0.0, 0.0, 0.0], 'end': [0.0, 0.0, AORTA_LENGTH],
                         'radius': params['aorta_radius']}],
            'branches': branches + [copy.deepcopy(i) for i in ILIACS]}


def generate(seed=DEFAULT_SEED, index=0):
    """The anatomy ``index`` of ``seed`` as a validated Scene (deterministic)."""
    return scene_from_dict(scene_dict(parameters(seed, index)))


def anatomies(n, seed=DEFAULT_SEED):
    """(parameters, Scene) of anatomies 0..n-1 of ``seed``."""
    out = []
    for index in range(n):
        params = parameters(seed, index)
        out.append((params, scene_from_dict(scene_dict(params))))
    return out


def within_ranges(params):
    """The names of the parameters of ``params`` outside their RANGES (empty: all within)."""
    bad = []

    def check(label, value, bounds):
        if not (bounds[0] - 1e-12 <= value <= bounds[1] + 1e-12) or not math.isfinite(value):
            bad.append(f'{label}={value} not in {bounds}')

    check('aorta_radius', params['aorta_radius'], RANGES['aorta_radius'])
    b = params['branches']
    for name in TARGETS:
        check(f'{name}.take_off_angle_deg', b[name]['take_off_angle_deg'], RANGES['take_off_angle_deg'][name])
        check(f'{name}.azimuth_deg', b[name]['azimuth_deg'], RANGES['azimuth_deg'][name])
        check(f'{name}.radius', b[name]['radius'], RANGES['radius'])
        check(f'{name}.length', b[name]['length'], RANGES['length'])
        if name in RANGES['height']:
            check(f'{name}.height', b[name]['height'], RANGES['height'][name])
    rise = b['superior_mesenteric']['height'] - max(b['left_renal']['height'], b['right_renal']['height'])
    check('superior_mesenteric.above_renal', round(rise, 4), RANGES['sma_above_renal'])
    return bad

"""Seeded random aortic anatomies for the evaluation (``make eval``), as vessel maps. No rclpy.

Each anatomy is a dict in catheter_navigation's scene format (LPS: x the
patient's left, y posterior, z cranial, origin at the iliac bifurcation;
built into a validated Scene by ``scene_from_dict``). Every angle is the
anatomists' one: a branch's ``distal angle`` is between the branch and its
parent *below* the ostium (caudal for the aorta). Three families
(``FAMILIES``), each drawn uniformly from its ``FAMILY_RANGES`` (the sources
of every range: docs/anatomy.md, "Where the generated anatomies come from"):

- ``normal``: the straight abdominal aorta of the bundled ``aorta`` map
  (220 mm, radius 8-14 mm, both iliacs 40.5 deg from the caudal aorta), the
  four targets (left and right renal, SMA, IMA) leaving caudally, the
  renals turning further caudally 15-30 mm past their ostium; the catheter
  up the left iliac (``access: left_iliac``, stage travel [-0.09, 0.13] m).
- ``aaa``: an infrarenal aneurysm (sac 50-70 mm wide, 60-100 mm long, tapering
  smoothly into the aorta) below a 10-25 mm neck, the IMA from the sac, the
  aorta's centreline curving 10-30 deg in the sagittal plane, curved common
  iliacs (50-60 mm, curving posteriorly), the celiac trunk above the SMA
  (not a target) and the descending thoracic aorta above it, for two
  accesses: up the left iliac, and down the aorta from above.
- ``fevar``: ``aaa`` with a neck of 4-15 mm and a fenestrated main-body graft
  (``grafts``) from above the SMA down into the left iliac, 10-20 % over the
  neck's radius, fenestrations for both renals (6 or 8 mm) and the SMA
  (8 mm); the IMA is covered by the graft and no target.

Values are rounded to 0.1 mm and 0.1 deg (the ranges' ends are on that
grid, so rounding keeps every value within its range).

``generate(seed, index, family=...)`` is deterministic: a numpy Generator
seeded from ``[seed, index]`` (``numpy.random.default_rng``: PCG64 through a
SeedSequence, the same on every machine and numpy version that keeps that
stream) draws in a fixed order. The family ``normal`` keeps that seed; the
others add a fixed number per family so that their streams differ. The
evaluation's default seed is ``DEFAULT_SEED`` (2026); the tests use other
seeds. The bundled ``aaa`` and ``aaa_fevar`` maps are ``aaa_scene_dict`` of
fixed parameters (catheter_evaluation.scenes).
"""

import copy
import math

import numpy as np

from catheter_navigation.vessel_map import scene_from_dict
from catheter_evaluation import shapes

DEFAULT_SEED = 2026           # make eval's; the tests use other seeds
FAMILIES = ('normal', 'aaa', 'fevar')
FAMILY_STREAM = {'normal': (), 'aaa': (1,), 'fevar': (2,)}   # appended to [seed, index]

AORTA_LENGTH = 0.22           # m, from the bifurcation (normal)
INSERTION_LIMITS = (-0.09, 0.13)   # m: the groin access's stage travel (as the bundled aorta map's)
# m: the same up the curved iliac of an aaa/fevar anatomy: its path is longer, and the physics' 0.15 m of
# shaft pushes from inside the iliac only to 0.119 m (the celiac, the highest ostium, is 140 mm up: the
# straight tip reaches 0.235 m)
AAA_INSERTION_LIMITS = (-0.09, 0.115)
ACCESS = 'left_iliac'
HEADING_TOLERANCE_DEG = 20.0
ILIACS = ({'name': 'left_iliac', 'parent': 'aorta', 'height': 0.0, 'azimuth_deg': 0.0,
           'distal_angle_deg': 40.5, 'radius': 0.005, 'length': 0.10, 'target': False},
          {'name': 'right_iliac', 'parent': 'aorta', 'height': 0.0, 'azimuth_deg': 180.0,
           'distal_angle_deg': 40.5, 'radius': 0.005, 'length': 0.10, 'target': False})

# The target branches in the order the evaluation cannulates them.
TARGETS = ('left_renal', 'right_renal', 'superior_mesenteric', 'inferior_mesenteric')
FAMILY_TARGETS = {'normal': TARGETS, 'aaa': TARGETS,
                  'fevar': ('left_renal', 'right_renal', 'superior_mesenteric')}
BRANCH_TYPES = {'left_renal': 'renal', 'right_renal': 'renal',
                'superior_mesenteric': 'SMA', 'inferior_mesenteric': 'IMA', 'celiac_trunk': 'celiac'}
# normal: the old family's nominal azimuths in LPS (anterior is -y: the SMA at -90, the IMA anterior-left)
NOMINAL_AZIMUTH_DEG = {'left_renal': 0.0, 'right_renal': 180.0, 'superior_mesenteric': -90.0,
                       'inferior_mesenteric': -70.0}
AZIMUTH_SPREAD_DEG = 25.0
# A drawn distal angle is measured back from the map within this (the parent's polyline tangent and the
# 0.01 mm grid of the file); the tests allow it and no more.
MEASURED_ANGLE_TOLERANCE_DEG = 0.2

DISTAL_ANGLE_DEG = {'left_renal': (60.0, 100.0), 'right_renal': (60.0, 100.0),
                    'superior_mesenteric': (30.0, 70.0), 'inferior_mesenteric': (20.0, 60.0)}

# (low, high) of every drawn parameter per family; lengths in m, angles in deg.
FAMILY_RANGES = {
    'normal': {
        'aorta_radius': (0.008, 0.014),
        'distal_angle_deg': DISTAL_ANGLE_DEG,
        'height': {'right_renal': (0.090, 0.115), 'left_renal': (0.100, 0.125),
                   'inferior_mesenteric': (0.030, 0.060)},
        'sma_above_renal': (0.005, 0.020),
        'azimuth_deg': {name: (nominal - AZIMUTH_SPREAD_DEG, nominal + AZIMUTH_SPREAD_DEG)
                        for name, nominal in NOMINAL_AZIMUTH_DEG.items()},
        'radius': (0.002, 0.004),
        'length': (0.060, 0.080),
        'renal_straight_past_ostium': (0.015, 0.030),
        'renal_caudal_turn_deg': (15.0, 30.0),
    },
}
_AAA = {
    'suprarenal_radius': (0.0085, 0.0115),
    'neck_radius': (0.0090, 0.0140),
    'distal_aorta_radius': (0.0060, 0.0080),
    'below_sac': (0.005, 0.015),
    'sac_radius': (0.025, 0.035),
    'sac_length': (0.060, 0.100),
    'neck_length': (0.010, 0.025),
    'aorta_turn_deg': (10.0, 30.0),
    'thoracic_length': (0.120, 0.140),
    'renal_offset': (0.0, 0.012),          # |right - left|; the right one higher with RIGHT_RENAL_HIGHER
    'sma_above_renal': (0.003, 0.012),
    'celiac_above_sma': (0.015, 0.022),
    'ima_height': (0.030, 0.040),
    'bifurcation_angle_deg': (24.0, 46.0),
    'iliac_asymmetry_deg': (0.0, 15.0),
    'iliac_radius': (0.0042, 0.0050),
    'iliac_length': (0.050, 0.060),
    'iliac_turn_deg': (15.0, 35.0),
    'distal_angle_deg': dict(DISTAL_ANGLE_DEG, celiac_trunk=(60.0, 100.0)),
    # Beregi's axial angles, + anterior: right renal (-10, +55), left renal (-55, +30)
    'renal_anterior_deg': {'right_renal': (-10.0, 55.0), 'left_renal': (-55.0, 30.0)},
    'azimuth_deg': {'superior_mesenteric': (-100.0, -80.0), 'inferior_mesenteric': (-75.0, -45.0),
                    'celiac_trunk': (-100.0, -80.0)},
    'radius': {'left_renal': (0.0027, 0.0035), 'right_renal': (0.0027, 0.0035),
               'superior_mesenteric': (0.0030, 0.0040), 'inferior_mesenteric': (0.0018, 0.0020),
               'celiac_trunk': (0.0026, 0.0040)},
    'length': {'left_renal': (0.035, 0.060), 'right_renal': (0.035, 0.060),
               'superior_mesenteric': (0.060, 0.080), 'inferior_mesenteric': (0.030, 0.050),
               'celiac_trunk': (0.020, 0.030)},
    'straight_past_ostium': {'left_renal': (0.015, 0.030), 'right_renal': (0.015, 0.030),
                             'superior_mesenteric': (0.020, 0.035)},
    'caudal_turn_deg': {'left_renal': (15.0, 30.0), 'right_renal': (15.0, 30.0),
                        'superior_mesenteric': (20.0, 35.0)},
}
FAMILY_RANGES['aaa'] = _AAA
FAMILY_RANGES['fevar'] = dict(copy.deepcopy(_AAA), neck_length=(0.004, 0.015), graft_oversize=(0.10, 0.20))
RANGES = FAMILY_RANGES['normal']        # the normal family's (the old name)
RIGHT_RENAL_HIGHER = 0.57               # share of anatomies whose right renal is the higher one
RENAL_FENESTRATIONS = (0.006, 0.008)    # m, one drawn per renal
SMA_FENESTRATION = 0.008                # m
SAC_STEEPEST_SLOPE = 0.9                # the sac's wall never steeper than this (dr/ds): its length's floor
ILIAC_STRAIGHT = 0.020                  # m of a common iliac straight before it curves (past its ostium and chord)
EXTERNAL_ILIAC = {'length': 0.045, 'radius': 0.0040, 'turn_deg': 20.0}   # towards anterior, to the groin
AORTA_SPACING = 0.005                   # m between the aorta's centreline points
AORTA_TIP_CLEARANCE = 0.06              # m of aorta left below the from-above stage's deepest base


def _draw(rng, bounds, decimals):
    low, high = bounds
    return round(float(rng.uniform(low, high)), decimals)


def _rng(seed, index, family):
    return np.random.default_rng([int(seed), int(index), *FAMILY_STREAM[family]])


def _check_family(family):
    if family not in FAMILIES:
        raise ValueError(f'family: {family!r} is not one of {list(FAMILIES)}')


def parameters(seed, index, family='normal'):
    """The drawn parameters of anatomy ``index`` of ``seed`` in ``family``: a JSON-able dict."""
    _check_family(family)
    rng = _rng(seed, index, family)
    if family == 'normal':
        return _normal_parameters(rng, seed, index)
    return _aaa_parameters(rng, seed, index, family)


def _normal_parameters(rng, seed, index):
    ranges = FAMILY_RANGES['normal']
    aorta_radius = _draw(rng, ranges['aorta_radius'], 4)
    branches = {}
    for name in TARGETS:   # a fixed order of draws
        branches[name] = {
            'distal_angle_deg': _draw(rng, ranges['distal_angle_deg'][name], 1),
            'azimuth_deg': _draw(rng, ranges['azimuth_deg'][name], 1),
            'radius': _draw(rng, ranges['radius'], 4),
            'length': _draw(rng, ranges['length'], 4),
        }
    for name in ('right_renal', 'left_renal', 'inferior_mesenteric'):
        branches[name]['height'] = _draw(rng, ranges['height'][name], 4)
    higher_renal = max(branches['left_renal']['height'], branches['right_renal']['height'])
    branches['superior_mesenteric']['height'] = round(higher_renal + _draw(rng, ranges['sma_above_renal'], 4), 4)
    for name in ('left_renal', 'right_renal'):
        branches[name]['straight_past_ostium'] = _draw(rng, ranges['renal_straight_past_ostium'], 4)
        branches[name]['caudal_turn_deg'] = _draw(rng, ranges['renal_caudal_turn_deg'], 1)
    return {'family': 'normal', 'seed': int(seed), 'index': int(index), 'aorta_radius': aorta_radius,
            'branches': {name: branches[name] for name in TARGETS}}


def _aaa_parameters(rng, seed, index, family):
    ranges = FAMILY_RANGES[family]
    p = {'family': family, 'seed': int(seed), 'index': int(index)}
    for key in ('suprarenal_radius', 'neck_radius', 'distal_aorta_radius', 'below_sac', 'sac_radius'):
        p[key] = _draw(rng, ranges[key], 4)
    # a wide sac is a long one: its wall never steeper than SAC_STEEPEST_SLOPE
    floor = math.pi * (p['sac_radius'] - p['distal_aorta_radius']) / SAC_STEEPEST_SLOPE
    low, high = ranges['sac_length']
    p['sac_length'] = _draw(rng, (min(high, max(low, math.ceil(floor * 1e4) / 1e4)), high), 4)
    for key in ('neck_length', 'thoracic_length', 'renal_offset', 'sma_above_renal', 'celiac_above_sma',
                'ima_height', 'iliac_radius', 'iliac_length'):
        p[key] = _draw(rng, ranges[key], 4)
    for key in ('aorta_turn_deg', 'bifurcation_angle_deg', 'iliac_asymmetry_deg', 'iliac_turn_deg'):
        p[key] = _draw(rng, ranges[key], 1)
    p['right_renal_higher'] = bool(rng.uniform() < RIGHT_RENAL_HIGHER)
    branches = {}
    for name in ('left_renal', 'right_renal', 'superior_mesenteric', 'inferior_mesenteric', 'celiac_trunk'):
        b = {'distal_angle_deg': _draw(rng, ranges['distal_angle_deg'][name], 1)}
        if name in ranges['renal_anterior_deg']:
            b['anterior_deg'] = _draw(rng, ranges['renal_anterior_deg'][name], 1)
        else:
            b['azimuth_deg'] = _draw(rng, ranges['azimuth_deg'][name], 1)
        b['radius'] = _draw(rng, ranges['radius'][name], 4)
        b['length'] = _draw(rng, ranges['length'][name], 4)
        if name in ranges['straight_past_ostium']:
            b['straight_past_ostium'] = _draw(rng, ranges['straight_past_ostium'][name], 4)
            b['caudal_turn_deg'] = _draw(rng, ranges['caudal_turn_deg'][name], 1)
        branches[name] = b
    p['branches'] = branches
    if family == 'fevar':
        p['graft_oversize'] = _draw(rng, ranges['graft_oversize'], 3)
        p['renal_fenestrations'] = {name: float(RENAL_FENESTRATIONS[int(rng.integers(2))])
                                    for name in ('left_renal', 'right_renal')}
    return p


# -- the maps ------------------------------------------------------------------

def scene_dict(params):
    """The vessel map (the scene format, as a dict) of ``parameters(...)``."""
    family = params.get('family', 'normal')
    name = f'{family}_s{params["seed"]}_{params["index"]:03d}'
    description = f'Generated {family} abdominal aorta (seed {params["seed"]}, index {params["index"]})'
    if family == 'normal':
        return _normal_scene_dict(params, name, description)
    return aaa_scene_dict(params, name, description, fenestrated=family == 'fevar')


def _normal_scene_dict(params, name, description):
    aorta = {'name': 'aorta', 'start': [0.0, 0.0, 0.0], 'end': [0.0, 0.0, AORTA_LENGTH],
             'radius': params['aorta_radius']}
    aorta_rows = [[0.0, 0.0, 0.0, params['aorta_radius']], [0.0, 0.0, AORTA_LENGTH, params['aorta_radius']]]
    branches = []
    for name_, b in params['branches'].items():
        branches.append({'name': name_, 'parent': 'aorta', 'centreline': shapes.branch_rows(
            aorta_rows, b['height'], math.radians(b['azimuth_deg']), math.radians(b['distal_angle_deg']),
            b['radius'], b['length'], b.get('straight_past_ostium', 0.0),
            math.radians(b.get('caudal_turn_deg', 0.0))), 'target': True})
    return {'name': name, 'description': description, 'heading_tolerance_deg': HEADING_TOLERANCE_DEG,
            'insertion_limits': list(INSERTION_LIMITS), 'access': ACCESS, 'vessels': [aorta],
            'branches': branches + [copy.deepcopy(i) for i in ILIACS]}


def heights(params):
    """m of arc length up the aorta from the bifurcation: every ostium's origin and the sac's ends."""
    sac_bottom = params['below_sac']
    sac_top = sac_bottom + params['sac_length']
    lowest_renal = sac_top + params['neck_length']
    higher_renal = lowest_renal + params['renal_offset']
    right_higher = params['right_renal_higher']
    sma = higher_renal + params['sma_above_renal']
    celiac = sma + params['celiac_above_sma']
    return {'sac_bottom': sac_bottom, 'sac_top': sac_top,
            'left_renal': lowest_renal if right_higher else higher_renal,
            'right_renal': higher_renal if right_higher else lowest_renal,
            'lowest_renal': lowest_renal, 'superior_mesenteric': sma, 'celiac_trunk': celiac,
            'inferior_mesenteric': params['ima_height'], 'top': celiac + params['thoracic_length']}


def aorta_radius_function(params):
    """r(s) (m) of the aorta at arc length s: the sac a sin^2 bulge over a linear base."""
    h = heights(params)
    anchors_s = [0.0, h['sac_bottom'], h['sac_top'], h['lowest_renal'], h['superior_mesenteric'], h['top']]
    anchors_r = [params['distal_aorta_radius'], params['distal_aorta_radius'], params['neck_radius'],
                 params['neck_radius'], params['suprarenal_radius'], params['suprarenal_radius']]

    def radius(s):
        base = float(np.interp(s, anchors_s, anchors_r))
        if h['sac_bottom'] < s < h['sac_top']:
            u = (s - h['sac_bottom']) / params['sac_length']
            base += (params['sac_radius'] - base) * math.sin(math.pi * u) ** 2
        return base
    return radius


def aorta_points(params, spacing=AORTA_SPACING):
    """The aorta's centreline (N, 3) from the bifurcation up: an arc turning ``aorta_turn_deg`` towards
    posterior, tilted so that its chord from the bifurcation to the lowest renal is along +z."""
    h = heights(params)
    turn = math.radians(params['aorta_turn_deg'])
    tilt = 0.5 * turn * h['lowest_renal'] / h['top']     # anterior at the bifurcation
    start = shapes.rotate_towards(np.array([0.0, 0.0, 1.0]), np.array([0.0, -1.0, 0.0]), tilt)
    return shapes.path([0.0, 0.0, 0.0], start, [(h['top'], turn, np.array([0.0, 1.0, 0.0]))], spacing)


def iliac_rows(params, side, aorta_rows):
    """A common iliac then its external iliac, from the aorta's first point outwards."""
    caudal = -shapes.line(aorta_rows).tangent_at(0.0)
    half = 0.5 * params['bifurcation_angle_deg']
    asym = min(params['iliac_asymmetry_deg'], params['bifurcation_angle_deg'] - 10.0)
    # the aorta leans left: the left iliac leaves at the smaller angle
    angle = math.radians(half - 0.5 * asym if side == 'left' else half + 0.5 * asym)
    lateral = np.array([1.0 if side == 'left' else -1.0, 0.0, 0.0])
    direction = shapes.rotate_towards(caudal, lateral, angle)
    common = params['iliac_length']
    ext = EXTERNAL_ILIAC
    points = shapes.path([0.0, 0.0, 0.0], direction, [
        (ILIAC_STRAIGHT, 0.0, lateral),
        (common - ILIAC_STRAIGHT, math.radians(params['iliac_turn_deg']), np.array([0.0, 1.0, 0.0])),
        (ext['length'], math.radians(ext['turn_deg']), np.array([0.0, -1.0, 0.0]))])

    def radius(s):
        return float(np.interp(s, [0.0, common, common + 0.010], [params['iliac_radius'], params['iliac_radius'],
                                                                   ext['radius']]))
    return shapes.rows(points, radius)


def _azimuth_deg(name, b):
    if 'anterior_deg' in b:   # Beregi: + anterior (-y); right renal from -x, left renal from +x
        return 180.0 + b['anterior_deg'] if name == 'right_renal' else -b['anterior_deg']
    return b['azimuth_deg']


def graft_rows(params, aorta_rows, left_iliac_rows):
    """The main body's centreline: from the left common iliac up the aorta to between the SMA and the
    celiac, its radius (1 + oversize) x the neck's in the aorta and x the iliac's in the iliac."""
    h = heights(params)
    oversize = 1.0 + params['graft_oversize']
    aorta, iliac = shapes.line(aorta_rows), shapes.line(left_iliac_rows)
    iliac_low, iliac_join = params['iliac_length'] - 0.010, 0.020
    aorta_join = h['sac_bottom'] + 0.3 * params['sac_length']
    top = 0.5 * (h['superior_mesenteric'] + h['celiac_trunk'])
    down_iliac = iliac.at(np.arange(iliac_low, iliac_join, -shapes.SPACING))
    p0, p1 = iliac.at(iliac_join), aorta.at(aorta_join)
    span = float(np.linalg.norm(p1 - p0))
    m0, m1 = -iliac.tangent_at(iliac_join) * span, aorta.tangent_at(aorta_join) * span
    u = np.linspace(0.0, 1.0, 21)[:, None]
    blend = ((2 * u ** 3 - 3 * u ** 2 + 1) * p0 + (u ** 3 - 2 * u ** 2 + u) * m0
             + (-2 * u ** 3 + 3 * u ** 2) * p1 + (u ** 3 - u ** 2) * m1)
    up_aorta = aorta.at(np.append(np.arange(aorta_join, top, AORTA_SPACING), top))
    points = np.vstack([down_iliac, blend, up_aorta[1:]])
    arc = shapes.arc_lengths(points)
    iliac_part = float(arc[len(down_iliac) - 1])
    join_end = float(arc[len(down_iliac) + len(blend) - 2])
    r_iliac, r_aorta = oversize * params['iliac_radius'], oversize * params['neck_radius']
    return shapes.rows(points, lambda s: float(np.interp(s, [iliac_part, join_end], [r_iliac, r_aorta])))


def aaa_scene_dict(params, name, description, fenestrated=False, celiac_target=False):
    """The map of an ``aaa``/``fevar`` parameter set (also the bundled ``aaa`` and ``aaa_fevar``)."""
    h = heights(params)
    aorta_rows = shapes.rows(aorta_points(params), aorta_radius_function(params))
    branches = []
    targets = FAMILY_TARGETS['fevar' if fenestrated else 'aaa']
    for branch_name in ('left_renal', 'right_renal', 'superior_mesenteric', 'inferior_mesenteric', 'celiac_trunk'):
        b = params['branches'][branch_name]
        rows = shapes.branch_rows(aorta_rows, h[branch_name], math.radians(_azimuth_deg(branch_name, b)),
                                  math.radians(b['distal_angle_deg']), b['radius'], b['length'],
                                  b.get('straight_past_ostium', 0.0), math.radians(b.get('caudal_turn_deg', 0.0)))
        target = branch_name in targets or (branch_name == 'celiac_trunk' and celiac_target)
        branches.append({'name': branch_name, 'parent': 'aorta', 'centreline': rows, 'target': target})
    left, right = iliac_rows(params, 'left', aorta_rows), iliac_rows(params, 'right', aorta_rows)
    branches += [{'name': 'left_iliac', 'parent': 'aorta', 'centreline': left, 'target': False},
                 {'name': 'right_iliac', 'parent': 'aorta', 'centreline': right, 'target': False}]
    aorta_length = shapes.line(aorta_rows).length
    above = {'vessel': 'aorta',
             'insertion_limits': [0.0, round(aorta_length - h['inferior_mesenteric'] - AORTA_TIP_CLEARANCE, 3)]}
    data = {'name': name, 'description': description, 'heading_tolerance_deg': HEADING_TOLERANCE_DEG,
            'insertion_limits': list(AAA_INSERTION_LIMITS), 'access': [ACCESS, above],
            'vessels': [{'name': 'aorta', 'centreline': aorta_rows}], 'branches': branches}
    if fenestrated:
        fenestrations = [{'target': n, 'diameter': params['renal_fenestrations'][n]}
                         for n in ('left_renal', 'right_renal')]
        fenestrations.append({'target': 'superior_mesenteric', 'diameter': SMA_FENESTRATION})
        data['grafts'] = [{'name': 'main_body', 'centreline': graft_rows(params, aorta_rows, left),
                           'fenestrations': fenestrations}]
    return data


# -- the anatomies as scenes -----------------------------------------------------

def generate(seed=DEFAULT_SEED, index=0, family='normal', access=None):
    """The anatomy ``index`` of ``seed`` in ``family`` as a validated Scene for ``access`` (None: the first)."""
    return scene_from_dict(scene_dict(parameters(seed, index, family)), access=access)


def anatomies(n, seed=DEFAULT_SEED, family='normal'):
    """(parameters, Scene) of anatomies 0..n-1 of ``seed`` in ``family`` (each in its first access)."""
    out = []
    for index in range(n):
        params = parameters(seed, index, family)
        out.append((params, scene_from_dict(scene_dict(params))))
    return out


def within_ranges(params):
    """The names of the parameters of ``params`` outside their family's ranges (empty: all within)."""
    family = params.get('family', 'normal')
    ranges = FAMILY_RANGES[family]
    bad = []

    def check(label, value, bounds):
        if not math.isfinite(value) or not (bounds[0] - 1e-12 <= value <= bounds[1] + 1e-12):
            bad.append(f'{label}={value} not in {bounds}')

    b = params['branches']
    if family == 'normal':
        check('aorta_radius', params['aorta_radius'], ranges['aorta_radius'])
        for name in TARGETS:
            check(f'{name}.distal_angle_deg', b[name]['distal_angle_deg'], ranges['distal_angle_deg'][name])
            check(f'{name}.azimuth_deg', b[name]['azimuth_deg'], ranges['azimuth_deg'][name])
            check(f'{name}.radius', b[name]['radius'], ranges['radius'])
            check(f'{name}.length', b[name]['length'], ranges['length'])
            if name in ranges['height']:
                check(f'{name}.height', b[name]['height'], ranges['height'][name])
        for name in ('left_renal', 'right_renal'):
            check(f'{name}.straight_past_ostium', b[name]['straight_past_ostium'],
                  ranges['renal_straight_past_ostium'])
            check(f'{name}.caudal_turn_deg', b[name]['caudal_turn_deg'], ranges['renal_caudal_turn_deg'])
        rise = b['superior_mesenteric']['height'] - max(b['left_renal']['height'], b['right_renal']['height'])
        check('superior_mesenteric.above_renal', round(rise, 4), ranges['sma_above_renal'])
        return bad
    for key, bounds in ranges.items():
        if isinstance(bounds, tuple):
            check(key, params[key], bounds)
    for name, branch in b.items():
        for key in ('distal_angle_deg', 'radius', 'length', 'straight_past_ostium', 'caudal_turn_deg'):
            if key in branch:
                check(f'{name}.{key}', branch[key], ranges[key][name])
        if 'anterior_deg' in branch:
            check(f'{name}.anterior_deg', branch['anterior_deg'], ranges['renal_anterior_deg'][name])
        else:
            check(f'{name}.azimuth_deg', branch['azimuth_deg'], ranges['azimuth_deg'][name])
    return bad

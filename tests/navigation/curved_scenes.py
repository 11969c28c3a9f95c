"""Curved scenes for the navigator's and the scoring's tests: an aorta whose centreline bows posteriorly
(its tangent turns 20 deg from the bifurcation up) and tapers, a left renal leaving it caudally and
curving on caudally, a branch angled cranially, the left iliac; both accesses (the groin, from above)."""

import math

import numpy as np

from catheter_navigation.centreline import Centreline

AORTA_LENGTH = 0.25          # m of centreline
AORTA_TURN = math.radians(20.0)
RENAL_HEIGHT = 0.12          # m of arc up the aorta where the renal's centreline starts
RENAL_DISTAL_ANGLE = math.radians(65.0)
CRANIAL_HEIGHT = 0.10
CRANIAL_DISTAL_ANGLE = math.radians(120.0)


def aorta_centreline():
    bend = AORTA_LENGTH / AORTA_TURN          # m: the radius of the arc
    theta = np.linspace(0.0, AORTA_TURN, 21)
    points = np.column_stack([np.zeros_like(theta), bend * (1.0 - np.cos(theta)), bend * np.sin(theta)])
    return Centreline(points, np.linspace(0.009, 0.011, len(theta)))


def _rows(points, radius):
    return [[*map(float, p), radius] for p in points]


def branch_rows(height, distal_angle, caudal_turn=0.0, radius=0.003):
    """A branch's centreline from the aorta's centreline at arc length ``height`` towards +x, at
    ``distal_angle`` from the aorta's distal tangent, then (after 25 mm) turning ``caudal_turn`` more
    towards it over 30 mm."""
    aorta = aorta_centreline()
    origin = aorta.at(height)
    distal = -aorta.tangent_at(height)
    side = np.array([1.0, 0.0, 0.0])          # perpendicular to the aorta everywhere (it bows in y-z)

    def heading(angle):
        return math.cos(angle) * distal + math.sin(angle) * side

    points = [origin, origin + 0.025 * heading(distal_angle)]
    for k in range(1, 4):
        points.append(points[-1] + 0.010 * heading(distal_angle - caudal_turn * k / 3))
    points.append(points[-1] + 0.020 * heading(distal_angle - caudal_turn))
    return _rows(points, radius)


def curved_scene_data(grafts=()):
    return {
        'name': 'curved',
        'heading_tolerance_deg': 20.0,
        'insertion_limits': [-0.09, 0.13],
        'access': ['left_iliac', {'vessel': 'aorta', 'insertion_limits': [0.0, 0.20]}],
        'vessels': [{'name': 'aorta', 'centreline': _rows(aorta_centreline().points, 0.0)}],
        'branches': [
            {'name': 'left_renal', 'parent': 'aorta', 'target': True,
             'centreline': branch_rows(RENAL_HEIGHT, RENAL_DISTAL_ANGLE, caudal_turn=math.radians(25.0))},
            {'name': 'cranial', 'parent': 'aorta', 'target': True,
             'centreline': branch_rows(CRANIAL_HEIGHT, CRANIAL_DISTAL_ANGLE)},
            {'name': 'left_iliac', 'parent': 'aorta', 'height': 0.0, 'azimuth_deg': 0.0, 'distal_angle_deg': 40.5,
             'radius': 0.005, 'length': 0.10, 'target': False},
        ],
        'grafts': list(grafts),
    }


def with_tapering_radii(data):
    """The aorta's rows with its tapering radii (curved_scene_data writes 0 as a placeholder)."""
    aorta = aorta_centreline()
    data['vessels'][0]['centreline'] = [[*map(float, p), float(r)] for p, r in zip(aorta.points, aorta.radii)]
    return data


def curved_scene(access=None, grafts=()):
    """The curved scene (a vessel_map.Scene) for ``access`` (None: the groin)."""
    from catheter_navigation.vessel_map import scene_from_dict
    return scene_from_dict(with_tapering_radii(curved_scene_data(grafts)), access)


def renal_graft(fenestrated=True):
    """A main-body graft in the aorta from 40 mm under the renal's origin to 40 mm over it (7 mm lumen),
    with a 6 mm fenestration for the renal, or none."""
    aorta = aorta_centreline()
    s = np.linspace(RENAL_HEIGHT - 0.04, RENAL_HEIGHT + 0.04, 9)
    graft = {'name': 'main_body', 'centreline': _rows(aorta.at(s), 0.007)}
    if fenestrated:
        graft['fenestrations'] = [{'target': 'left_renal', 'diameter': 0.006}]
    return graft

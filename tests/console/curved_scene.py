"""A curved scene for the drawings' tests: a 300 mm aorta bowing to the left and backwards, a sac, a
fenestrated main-body graft into the left iliac, both renals as targets through its fenestrations; the
catheter comes up the left iliac from the groin, or down the aorta from above."""

import numpy as np

from catheter_navigation.vessel_map import scene_from_dict

LENGTH = 0.30          # m of aorta, from the bifurcation up
BOW_X = 0.02           # m: how far its centreline bows to the left (+x) half-way up
BOW_Y = 0.008          # m: and backwards (+y)
SAC = (0.015, 0.085, 0.025)   # m: where the sac starts, ends, and its largest radius
SPACING = 0.001        # m between the file's centreline points, as a centreline tool writes them


def aorta_point(z):
    """A point of the aorta's centreline at height ``z`` (m) and its radius there (m)."""
    bow = float(np.sin(np.pi * z / LENGTH))
    radius = 0.007 + 0.004 * min(z / 0.015, 1.0) if z < 0.1 else 0.011 - 0.001 * min((z - 0.1) / 0.02, 1.0)
    low, high, peak = SAC
    if low < z < high:
        radius = max(radius, peak * float(np.sin(np.pi * (z - low) / (high - low))) ** 0.5)
    return [BOW_X * bow, BOW_Y * bow, float(z)], radius


def curved_scene_dict(spacing=SPACING):
    rows = []
    for z in np.linspace(0.0, LENGTH, int(round(LENGTH / spacing)) + 1):
        point, radius = aorta_point(z)
        rows.append([round(float(x), 6) for x in (*point, radius)])
    graft = [[round(float(x), 6) for x in aorta_point(z)[0]] + [0.0095] for z in np.linspace(0.005, 0.135, 27)]
    graft = [[0.02, 0.0, -0.035, 0.0045], [0.008, 0.0, -0.012, 0.006]] + graft
    return {
        'name': 'curved_test',
        'description': 'a 300 mm curved aorta with a sac and a fenestrated graft',
        'insertion_limits': [-0.05, 0.12],
        'access': ['left_iliac', {'vessel': 'aorta', 'insertion_limits': [0.0, 0.2]}],
        'vessels': [{'name': 'aorta', 'centreline': rows}],
        'branches': [
            {'name': 'left_renal', 'parent': 'aorta', 'height': 0.117, 'azimuth_deg': 0.0, 'distal_angle_deg': 90.0,
             'radius': 0.003, 'length': 0.05, 'target': True},
            {'name': 'right_renal', 'parent': 'aorta', 'height': 0.112, 'azimuth_deg': 180.0,
             'distal_angle_deg': 90.0, 'radius': 0.003, 'length': 0.05, 'target': True},
            {'name': 'left_iliac', 'parent': 'aorta', 'centreline': [[0.0, 0.0, 0.0, 0.0046], [0.02, 0.0, -0.035, 0.0046],
                                                                    [0.03, 0.005, -0.07, 0.0046]], 'target': False},
        ],
        'grafts': [{'name': 'main_body', 'centreline': graft,
                    'fenestrations': [{'target': 'left_renal', 'diameter': 0.006},
                                      {'target': 'right_renal', 'diameter': 0.007}]}],
    }


def curved_scene(spacing=SPACING, access=None):
    """The scene for ``access``: None, up the left iliac from the groin; 'aorta', down it from above."""
    return scene_from_dict(curved_scene_dict(spacing), access)

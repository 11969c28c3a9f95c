"""The scene as the page draws it, the two C-arm projections and the force colour scale (no rclpy).

The page draws each vessel, branch and graft as a tube along its centreline
at the local radius (:func:`scene_shapes` sends the centrelines as
catheter_navigation.drawing draws them), a graft's fenestrations as rings.

A biplane C-arm shows the patient from the front (anterior-posterior: the
catheter's x to the right, z up) and from the side (lateral: y to the
right, z up). The page draws both with orthographic cameras whose centre
and half height :func:`views` fixes from the scene's extent, and
:func:`project` says where a point of ``catheter_base`` lands in a view's
pixels: the browser tests look for the catheter's and the lumen's colours
there.
"""

import math

import numpy as np

from catheter_navigation.drawing import drawn_centreline, patient_axes, ring_extents

# The page's colours (also what the browser tests look for), as '#rrggbb'.
BACKGROUND = '#0d1117'
LUMEN = '#3b78c4'           # the vessel walls, drawn translucent
LUMEN_OPACITY = 0.35
CATHETER = '#3ee06a'        # the backbone (physical or model)
TIP = '#ff4fd8'
TARGET = '#ffb000'          # a target not reached yet
TARGET_REACHED = '#2fbf4f'
GRAFT = '#e8e8e8'           # a main-body stent graft: a thin translucent tube with its stent rings
GRAFT_OPACITY = 0.22
GRAFT_RING_SPACING = 0.015  # m between the drawn stent rings
FENESTRATION = '#19e6e6'    # a graft's fenestration: a ring drawn over the walls
FORCE_LOW = (255, 230, 0)   # a contact at no force: yellow
FORCE_HIGH = (230, 0, 0)    # at or above the threshold: red

MARGIN = 0.15       # share of the extent added around the scene in the projections
MIN_EXTENT = 0.05   # m: the smallest half height of a projection


def _point(p):
    return [round(float(x), 5) for x in p]


def scene_shapes(scene):
    """The scene's lumens, grafts and targets as plain data, m.

    A vessel, branch or graft is its centreline ``[[x, y, z, r], ...]``
    (:func:`drawn_centreline`); a branch's runs from its origin inside the
    parent's lumen to its far end, and its target marker sits at the ostium;
    a graft carries its fenestrations (centre, normal, radius).
    """
    vessels = [{'name': v.name, 'centreline': drawn_centreline(v.centreline)} for v in scene.vessels]
    branches = [{'name': b.name, 'parent': b.parent, 'centreline': drawn_centreline(b.centreline),
                 'ostium': _point(b.point(b.ostium)), 'target': bool(b.target)} for b in scene.branches]
    grafts = [{'name': g.name, 'centreline': drawn_centreline(g.centreline),
               'fenestrations': [{'target': f.target, 'centre': _point(f.centre), 'normal': _point(f.normal),
                                  'radius': round(float(f.radius), 5)} for f in g.fenestrations]}
              for g in scene.grafts]
    rings = [{'name': r.name, 'center': _point(r.center), 'normal': _point(r.normal),
              'inner_radius': float(r.inner_radius), 'outer_radius': float(r.outer_radius)}
             for r in scene.rings]
    targets = [{'name': r['name'], 'position': r['center']} for r in rings]
    targets += [{'name': b['name'], 'position': b['ostium']} for b in branches if b['target']]
    axes = patient_axes(scene)
    shapes = {'name': scene.name, 'description': scene.description, 'vessels': vessels,
              'branches': branches, 'grafts': grafts, 'rings': rings, 'targets': targets,
              'axes': [_point(a) for a in axes]}
    shapes['bounds'] = bounds(shapes, axes)
    return shapes


def bounds(shapes, axes=None):
    """(min, max), m, of everything :func:`scene_shapes` draws, the catheter's base included, along each
    of ``axes`` (rows, catheter_base; None: x, y, z): the box the projections must hold."""
    axes = np.eye(3) if axes is None else np.asarray(axes, dtype=float)
    corners = [np.zeros((1, 3))]
    for drawn in shapes['vessels'] + shapes['branches'] + shapes['grafts']:
        corners.append(np.array(ring_extents(drawn['centreline'], axes)))
    for r in shapes['rings']:
        centre = axes @ np.asarray(r['center'], dtype=float)
        corners.append(np.array([centre - r['outer_radius'], centre + r['outer_radius']]))
    stacked = np.vstack(corners)
    return [_point(stacked.min(axis=0)), _point(stacked.max(axis=0))]


# right and up unit vectors of each projection, and where its camera looks from, in the patient's axes
# (catheter_navigation.drawing.patient_axes: the file's x left, y posterior, z cranial)
VIEW_AXES = {
    'front': {'right': (1.0, 0.0, 0.0), 'up': (0.0, 0.0, 1.0), 'towards': (0.0, 1.0, 0.0)},
    'side': {'right': (0.0, 1.0, 0.0), 'up': (0.0, 0.0, 1.0), 'towards': (-1.0, 0.0, 0.0)},
}


def views(scene_bounds, aspect=1.0, axes=None):
    """The two projections' orthographic cameras: axes (unit, catheter_base), centre (m, catheter_base)
    and half height (m).

    ``scene_bounds`` is :func:`bounds` along ``axes`` (the scene's ``patient_axes``; None: x, y, z);
    ``aspect`` is the width / height of the page's views; both views share
    one half height, so a length looks the same in each.
    """
    axes = np.eye(3) if axes is None else np.asarray(axes, dtype=float)
    low, high = np.array(scene_bounds[0]), np.array(scene_bounds[1])
    centre = axes.T @ ((low + high) / 2)
    half = (high - low) / 2
    out = {}
    needed = MIN_EXTENT
    for view in VIEW_AXES.values():
        right, up = np.array(view['right']), np.array(view['up'])
        needed = max(needed, abs(half @ up), abs(half @ right) / aspect)
    needed *= 1 + MARGIN
    for name, view in VIEW_AXES.items():
        out[name] = {key: _point(axes.T @ np.array(view[key])) for key in ('right', 'up', 'towards')}
        out[name].update({'centre': _point(centre), 'half_height': round(float(needed), 5)})
    return out


def project(point, view, width, height):
    """Pixel (x right, y down) of a ``catheter_base`` point in a view of ``width`` x ``height`` px."""
    offset = np.asarray(point, dtype=float) - np.asarray(view['centre'], dtype=float)
    half_height = view['half_height']
    half_width = half_height * width / height
    x = offset @ np.asarray(view['right']) / half_width
    y = offset @ np.asarray(view['up']) / half_height
    return (width / 2) * (1 + x), (height / 2) * (1 - y)


def force_colour(force, threshold):
    """'#rrggbb' of a contact force: yellow at 0 N to red at ``threshold`` N and above."""
    if not math.isfinite(force) or threshold <= 0:
        share = 1.0
    else:
        share = min(max(force / threshold, 0.0), 1.0)
    rgb = [round(lo + share * (hi - lo)) for lo, hi in zip(FORCE_LOW, FORCE_HIGH)]
    return '#' + ''.join(f'{c:02x}' for c in rgb)


def hex_rgb(colour):
    """(r, g, b) 0-255 of '#rrggbb'."""
    return tuple(int(colour[i:i + 2], 16) for i in (1, 3, 5))


def colours():
    """The page's colours, as the scene message gives them to its script."""
    return {'background': BACKGROUND, 'lumen': LUMEN, 'lumen_opacity': LUMEN_OPACITY, 'catheter': CATHETER,
            'tip': TIP, 'target': TARGET, 'target_reached': TARGET_REACHED, 'graft': GRAFT,
            'graft_opacity': GRAFT_OPACITY, 'graft_ring_spacing': GRAFT_RING_SPACING, 'fenestration': FENESTRATION}

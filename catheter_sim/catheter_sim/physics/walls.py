"""The scene's static walls as convex MuJoCo geoms, and a check that they hold a catheter in; no rclpy.

MuJoCo collides convex shapes only, so a hollow vessel is a union of boxes
("staves") in one static body (geoms of one body never collide with each
other): ``staves`` tangent-plane boxes around the lumen, in rings
``ring_length`` long, overlapping their neighbours both around and along.
Each stave's inner face lies on the lumen radius at its middle, so the lumen
is the polygon whose inscribed circle is the vessel's radius: no box pokes
into the lumen. The boxes are wide enough to overlap at the outer face too,
so the wall is ``thickness`` thick at every seam.

Ostia are cut, not drawn: a stave that crosses a connected tube's lumen (a
branch's lumen, from its origin on the parent's axis out through the
parent's wall; a parent's lumen, continued beyond its open ends; a sibling
branch's lumen) is split, around, along and through its thickness, down to
``junction_piece``, and every piece still crossing is left out. The wall
around an ostium is then within ``junction_piece`` of the ideal junction,
and the other tube's wall, ``thickness`` thick, covers what the cut left
open: no gap a catheter could pass, no ledge into the lumen. Nothing is
built in front of a vessel's open ends (where the catheter comes in), not
even a branch leaving there.

Frames are built right-handed (radial, tangential, axial): a frame with
determinant -1 turned into a quaternion gives a wrong rotation without a
word, and every box ends up unrotated.
"""

import math
from dataclasses import dataclass

import numpy as np

from catheter_kinematics.model import rotation_from_quaternion
from catheter_navigation.lumen import scene_tubes
from catheter_navigation.vessel_map import perpendicular_basis

EPSILON = 1e-9  # m: how far into a lumen a piece may touch without crossing it
RING_RAY_LEAD = 0.01  # m: rays through a ring start this far in front of it (beyond its thickness)


@dataclass(frozen=True)
class WallPiece:
    wall: str            # vessel, branch or ring name from the scene
    kind: str            # 'box' or 'capsule' (MuJoCo geom type)
    size: tuple          # MuJoCo geom size: box half-extents (3), capsule (radius, half-length)
    pos: tuple           # m, catheter_base
    quat: tuple          # (w, x, y, z), unit, a right-handed rotation (det +1)


@dataclass(frozen=True)
class WallSettings:
    thickness: float = 0.004      # m, radial thickness of a vessel wall (1 mm walls leak in MuJoCo; 4 mm hold)
    staves: int = 20              # boxes around a vessel's circumference (16-24 work)
    ring_length: float = 0.006    # m, axial length of one ring of staves (4-8 mm work)
    overlap: float = 0.08         # fraction each box overlaps its neighbours
    ring_thickness: float = 0.002  # m along a ring's normal (the scene's rings)
    ring_boxes: int = 24          # boxes around one of the scene's rings
    junction_piece: float = 0.001  # m: the smallest piece an ostium is cut with (the largest gap it leaves)


def _connected(tube, other):
    """Whether ``other``'s lumen opens into ``tube``'s wall: parent, child or sibling branch."""
    if other.name == tube.name:
        return False
    return other.parent == tube.name or tube.parent == other.name or (tube.parent and other.parent == tube.parent)


def _frames(axis, azimuths):
    """Right-handed frames (radial, tangential, axial) around ``axis``, shape (n, 3, 3), columns the axes."""
    e1, e2 = perpendicular_basis(axis)
    radial = np.cos(azimuths)[:, None] * e1 + np.sin(azimuths)[:, None] * e2
    tangential = np.cross(axis, radial)
    return np.stack([radial, tangential, np.broadcast_to(axis, radial.shape)], axis=2)


def _quaternions(rotations):
    """Unit quaternions (w, x, y, z) of proper rotation matrices (n, 3, 3) (Shepperd's method)."""
    quats = []
    for r in rotations:
        if np.linalg.det(r) < 0.0:
            raise ValueError('a wall frame is left-handed (det -1); it has no rotation quaternion')
        trace = np.trace(r)
        if trace > max(r[0, 0], r[1, 1], r[2, 2]):
            w = math.sqrt(1.0 + trace) / 2.0
            q = [w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w)]
        else:
            i = int(np.argmax([r[0, 0], r[1, 1], r[2, 2]]))
            j, k = (i + 1) % 3, (i + 2) % 3
            v = math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) / 2.0
            q = [0.0] * 4
            q[0] = (r[k, j] - r[j, k]) / (4 * v)
            q[1 + i] = v
            q[1 + j] = (r[j, i] + r[i, j]) / (4 * v)
            q[1 + k] = (r[k, i] + r[i, k]) / (4 * v)
        q = np.array(q) * (1.0 if q[0] >= 0.0 else -1.0)
        quats.append(q / np.linalg.norm(q))
    return np.array(quats).reshape(-1, 4)


def quaternion_matrix(quat):
    """The rotation matrix of a unit quaternion in MuJoCo's order (w, x, y, z)."""
    w, x, y, z = quat
    return rotation_from_quaternion(x, y, z, w)


def _tube_staves(tube, settings):
    """Every stave of a tube before the ostia are cut: centres (n, 3), frames (n, 3, 3), half-extents (n, 3)."""
    n_around = settings.staves
    half_width = (tube.radius + settings.thickness) * math.tan(math.pi / n_around) * (1.0 + settings.overlap)
    rings = max(1, math.ceil(tube.length / settings.ring_length - 1e-9))
    spacing = tube.length / rings
    azimuths = 2.0 * math.pi * np.arange(n_around) / n_around
    frames = _frames(tube.axis, azimuths)
    centres, rotations, halves = [], [], []
    for i in range(rings):
        low = max(0.0, (i - settings.overlap / 2.0) * spacing)        # open ends: nothing beyond them
        high = min(tube.length, (i + 1 + settings.overlap / 2.0) * spacing)
        middle = tube.start + (low + high) / 2.0 * tube.axis
        centres.append(middle + (tube.radius + settings.thickness / 2.0) * frames[:, :, 0])
        rotations.append(frames)
        halves.append(np.tile([settings.thickness / 2.0, half_width, (high - low) / 2.0], (n_around, 1)))
    return np.concatenate(centres), np.concatenate(rotations), np.concatenate(halves)


def _box_corners(centres, rotations, halves):
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    return centres[:, None, :] + np.einsum('nij,nkj->nki', rotations, signs[None, :, :] * halves[:, None, :])


def _box_segment_distance(centres, rotations, halves, start, axis, s_low, s_high):
    """Least distance (m) from each box to the segment ``start + s * axis``, s in [s_low, s_high] (may be inf).

    The distance from a convex box along a line is convex in s, so a golden
    section search over the part of the line the box projects onto finds it.
    """
    along = (centres - start) @ axis
    reach = np.linalg.norm(halves, axis=1)
    low = np.clip(along - reach, s_low, s_high)
    high = np.clip(along + reach, s_low, s_high)
    local_start = np.einsum('nji,nj->ni', rotations, start - centres)
    local_axis = np.einsum('nji,j->ni', rotations, axis)

    def distance(s):
        p = local_start + s[:, None] * local_axis
        return np.linalg.norm(p - np.clip(p, -halves, halves), axis=1)

    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = low.copy(), high.copy()
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    fc, fd = distance(c), distance(d)
    for _ in range(32):
        left = fc < fd
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        c_new = b - ratio * (b - a)
        d_new = a + ratio * (b - a)
        c, d = np.where(left, c_new, d), np.where(left, c, d_new)
        fc, fd = np.where(left, distance(c_new), fd), np.where(left, fc, distance(d_new))
    return np.minimum.reduce([distance(low), distance(high), fc, fd])


def _lumen_span(tube):
    """The axial range (s) of a tube's lumen as it cuts other walls."""
    return (-np.inf, np.inf) if tube.open_beyond_ends else (0.0, tube.length)


def _inside_lumen(points, tube):
    """Whether points (..., 3) lie strictly inside a tube's lumen (a branch's as a capsule from its origin)."""
    rel = points - tube.start
    s = rel @ tube.axis
    low, high = _lumen_span(tube)
    nearest = np.clip(s, low, high)
    return np.linalg.norm(rel - nearest[..., None] * tube.axis, axis=-1) < tube.radius - EPSILON


def _cut_ostia(boxes, cutters, settings):
    """Split the staves crossing a cutting lumen down to ``junction_piece``; leave out whatever still crosses."""
    centres, rotations, halves = boxes
    kept = []
    for _ in range(64):
        if not len(centres):
            break
        crossing = np.zeros(len(centres), bool)
        inside = np.zeros(len(centres), bool)
        corners = _box_corners(centres, rotations, halves)
        reach = np.linalg.norm(halves, axis=1)
        for cutter in cutters:
            low, high = _lumen_span(cutter)
            along = np.clip((centres - cutter.start) @ cutter.axis, low, high)
            apart = np.linalg.norm(centres - cutter.start - along[:, None] * cutter.axis, axis=1)
            close = np.nonzero(apart < reach + cutter.radius)[0]  # the only boxes that can cross it
            near = _box_segment_distance(centres[close], rotations[close], halves[close],
                                         cutter.start, cutter.axis, low, high)
            crossing[close] |= near < cutter.radius - EPSILON
            inside |= np.all(_inside_lumen(corners, cutter), axis=1)
        clear = ~crossing
        kept.append((centres[clear], rotations[clear], halves[clear]))
        # Split the crossing pieces still larger than junction_piece across their longest side (the radial
        # one too: a lumen crosses a wall obliquely, and a whole-thickness column would leave a pocket).
        splittable = crossing & ~inside & (np.max(halves, axis=1) > settings.junction_piece / 2.0)
        centres, rotations, halves = centres[splittable], rotations[splittable], halves[splittable]
        side = np.argmax(halves, axis=1)
        rows = np.arange(len(halves))
        child = halves.copy()
        child[rows, side] *= (1.0 + settings.overlap) / 2.0  # the halves overlap, and stay within their parent
        offset = np.zeros_like(halves)
        offset[rows, side] = halves[rows, side] - child[rows, side]
        shift = np.einsum('nij,nj->ni', rotations, offset)
        centres = np.concatenate([centres - shift, centres + shift])
        rotations = np.concatenate([rotations, rotations])
        halves = np.concatenate([child, child])
    return tuple(np.concatenate([k[i] for k in kept]) if kept else np.zeros((0,) + shape)
                 for i, shape in enumerate([(3,), (3, 3), (3,)]))


def _ring_boxes(ring, settings):
    """Boxes of one of the scene's rings: the inner faces on the opening's radius, so it stays clear."""
    n_around = settings.ring_boxes
    azimuths = 2.0 * math.pi * np.arange(n_around) / n_around
    frames = _frames(np.asarray(ring.normal, float), azimuths)
    depth = ring.outer_radius - ring.inner_radius
    half_width = ring.outer_radius * math.tan(math.pi / n_around) * (1.0 + settings.overlap)
    centres = np.asarray(ring.center, float) + (ring.inner_radius + depth / 2.0) * frames[:, :, 0]
    halves = np.tile([depth / 2.0, half_width, settings.ring_thickness / 2.0], (n_around, 1))
    return centres, frames, halves


def _pieces(name, boxes):
    centres, rotations, halves = boxes
    return [WallPiece(name, 'box', tuple(float(x) for x in h), tuple(float(x) for x in c),
                      tuple(float(x) for x in q))
            for c, h, q in zip(centres, halves, _quaternions(rotations))]


def wall_pieces(scene, settings=WallSettings()):
    """The scene's static walls as convex pieces (vessels, then branches, then rings), the ostia open."""
    tubes = scene_tubes(scene)
    pieces = []
    for tube in tubes:
        cutters = [other for other in tubes if _connected(tube, other)]
        pieces += _pieces(tube.name, _cut_ostia(_tube_staves(tube, settings), cutters, settings))
    for ring in scene.rings:
        pieces += _pieces(ring.name, _ring_boxes(ring, settings))
    return pieces


def add_wall_geoms(body, pieces, **attributes):
    """The pieces as geoms of ``body`` (a ``mujoco.MjsBody``), named ``wall:<wall>:<i>`` (i counting within
    each wall), with ``attributes`` (MjsGeom fields: contact settings); the geoms, in the pieces' order."""
    import mujoco
    types = {'box': mujoco.mjtGeom.mjGEOM_BOX, 'capsule': mujoco.mjtGeom.mjGEOM_CAPSULE}
    counts = {}
    geoms = []
    for piece in pieces:
        index = counts.get(piece.wall, 0)
        counts[piece.wall] = index + 1
        geom = body.add_geom(name=f'wall:{piece.wall}:{index}', type=types[piece.kind], pos=piece.pos,
                             quat=piece.quat, **attributes)
        geom.size[:len(piece.size)] = piece.size   # a capsule's two numbers leave the third as it is
        geoms.append(geom)
    return geoms


def walls_model(pieces):
    """A throwaway MuJoCo model and data holding nothing but the walls (for ray tests); geom i is piece i."""
    import mujoco
    spec = mujoco.MjSpec()
    add_wall_geoms(spec.worldbody.add_body(name='walls'), pieces)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)  # the geoms' world poses, which rays test against
    return model, data


def _components(mask):
    """Connected groups of True cells of a (rows, columns) grid whose columns wrap around."""
    labels = -np.ones(mask.shape, int)
    groups = []
    rows, columns = mask.shape
    for start in zip(*np.nonzero(mask)):
        if labels[start] >= 0:
            continue
        labels[start] = len(groups)
        stack, cells = [start], []
        while stack:
            i, j = stack.pop()
            cells.append((i, j))
            for a, b in ((i + 1, j), (i - 1, j), (i, (j + 1) % columns), (i, (j - 1) % columns)):
                if 0 <= a < rows and mask[a, b] and labels[a, b] < 0:
                    labels[a, b] = len(groups)
                    stack.append((a, b))
        groups.append(np.array(cells))
    return groups


def wall_survey(scene, pieces, settings=WallSettings(), spacing=0.0005):
    """Cast rays outwards from every tube's centreline onto a grid over its wall (``spacing`` m apart).

    Returns, per tube, the grid's axial positions (m), its azimuths (rad),
    and per ray how far (m) beyond the lumen surface it meets the first piece
    and how far it goes before it passes into a connected lumen (an ostium);
    inf when that does not happen within ``thickness``. A ray that meets
    neither leaves through a hole.
    """
    import mujoco
    model, data = walls_model(pieces)
    tubes = scene_tubes(scene)
    survey = {}
    steps = np.linspace(0.0, settings.thickness, max(2, math.ceil(settings.thickness / 0.0002) + 1))
    for tube in tubes:
        connected = [other for other in tubes if _connected(tube, other)]
        n_around = max(16, math.ceil(2.0 * math.pi * tube.radius / spacing))
        azimuths = 2.0 * math.pi * np.arange(n_around) / n_around
        s_values = np.arange(spacing / 2.0, tube.length, spacing)
        directions = np.ascontiguousarray(_frames(tube.axis, azimuths)[:, :, 0])
        centres = tube.start + s_values[:, None] * tube.axis
        reaches = np.full((len(s_values), n_around), np.inf)
        for other in connected:
            low, high = _lumen_span(other)
            along = np.clip((centres - other.start) @ other.axis, low, high)
            apart = np.linalg.norm(centres - other.start - along[:, None] * other.axis, axis=1)
            near = apart < tube.radius + settings.thickness + other.radius  # the rows this lumen can reach
            samples = (centres[near, None, None, :]
                       + (tube.radius * (1.0 + 1e-6) + steps[None, None, :, None]) * directions[None, :, None, :])
            inside = _inside_lumen(samples, other)
            first = np.where(inside.any(axis=2), steps[np.argmax(inside, axis=2)], np.inf)
            reaches[near] = np.minimum(reaches[near], first)
        beyond = np.full(reaches.shape, np.inf)
        geom = np.zeros(n_around, np.int32)
        distance = np.zeros(n_around)
        cutoff = tube.radius + settings.thickness
        for i, s in enumerate(s_values):
            if np.all(reaches[i] == 0.0):
                continue
            mujoco.mj_multiRay(model, data, tube.start + s * tube.axis, directions.reshape(-1), None, True, -1,
                               geom, distance, None, n_around, cutoff + 1e-6)
            hit = (geom >= 0) & (distance <= cutoff)
            beyond[i, hit] = np.maximum(distance[hit] - tube.radius, 0.0)
        survey[tube.name] = (s_values, azimuths, beyond, reaches)
    return survey


def _check_rings(scene, pieces, model, data):
    import mujoco
    names = [piece.wall for piece in pieces]   # walls_model's geom i is piece i
    geom = np.zeros(1, np.int32)
    for ring in scene.rings:
        normal = np.asarray(ring.normal, float)
        e1, e2 = perpendicular_basis(normal)
        for azimuth in np.linspace(0.0, 2.0 * math.pi, 72, endpoint=False):
            radial = math.cos(azimuth) * e1 + math.sin(azimuth) * e2
            for radius, solid in ((0.98 * ring.inner_radius, False),
                                  ((ring.inner_radius + ring.outer_radius) / 2.0, True)):
                start = ring.center + radius * radial - RING_RAY_LEAD * normal
                hit = mujoco.mj_ray(model, data, start, normal, None, True, -1, geom)
                on_ring = hit >= 0 and names[geom[0]] == ring.name and hit <= 2 * RING_RAY_LEAD
                if on_ring != solid:
                    where = f'{radius * 1e3:.1f} mm from its centre, azimuth {math.degrees(azimuth):.0f} deg'
                    raise ValueError(f'{ring.name}: {"gap" if solid else "obstruction"} {where}')


def check_walls(scene, pieces, catheter_diameter, settings=WallSettings()):
    """Raise ValueError naming the tube (or ring) and the place if its wall has a gap the catheter could pass."""
    survey = wall_survey(scene, pieces, settings, spacing=min(0.0005, catheter_diameter / 4.0))
    tubes = {t.name: t for t in scene_tubes(scene)}
    for name, (s_values, azimuths, beyond, reaches) in survey.items():
        spacing = s_values[1] - s_values[0] if len(s_values) > 1 else tubes[name].length
        arc = 2.0 * math.pi * tubes[name].radius / len(azimuths)
        for cells in _components(np.isinf(beyond) & np.isinf(reaches)):
            rows, columns = cells[:, 0], cells[:, 1]
            height = (rows.max() - rows.min() + 1) * spacing
            used = np.unique(columns)
            gaps = np.diff(np.concatenate([used, [used[0] + len(azimuths)]]))
            width = (len(azimuths) - gaps.max() + 1) * arc   # the columns spanned, wrapping around
            if min(height, width) > catheter_diameter:
                tube = tubes[name]
                i, j = cells[len(cells) // 2]
                frame = _frames(tube.axis, azimuths[[j]])[0]
                point = tube.start + s_values[i] * tube.axis + tube.radius * frame[:, 0]
                raise ValueError(f'{name}: gap of {min(height, width) * 1e3:.1f} mm at {s_values[i] * 1e3:.0f} mm '
                                 f'along it, azimuth {math.degrees(azimuths[j]):.0f} deg '
                                 f'({", ".join(f"{x * 1e3:.0f}" for x in point)}) mm')
    if scene.rings:
        _check_rings(scene, pieces, *walls_model(pieces))

"""The scene's static walls as convex MuJoCo geoms, and a check that they hold a catheter in; no rclpy.

MuJoCo collides convex shapes only, so a hollow vessel is a union of boxes
("staves") of the world body (geoms of one body never collide with each
other): ``staves`` boxes around each lumen's centreline (vessels, branches,
grafts: ``catheter_navigation.lumen.scene_lumens``), in rings along it up to
``ring_length`` long (the centreline's points merged where the lumen
between them stays within 20 um of the ring's, as on a finely sampled
centreline, longer segments split evenly), each ring's
frame carried along the curve without twist (parallel transport), so the
staves of neighbouring rings line up. A stave's inner face lies on the
lumen's surface along its middle (the line from the ring's start radius to
its end radius: on a tapering lumen the stave is tilted with the wall's
slope), so the lumen is inscribed in the staves' polygon and no box pokes
into it. Around, the boxes are wide enough to overlap at the outer face
too; along, each stave reaches the plane that bisects it and its
neighbour in the next ring at every corner (on a bend the outer side opens
up by ``(radius + thickness) tan(turn / 2)``, the inner side closes up as
much; the outer face overlaps the neighbour by ``overlap`` of a ring
besides): no gap and no ledge between rings.

Ostia are cut, not drawn: a stave that crosses a connected lumen (a
branch's lumen, from its origin inside the parent out through the parent's
wall; a parent's lumen, continued beyond its open ends (the proximal one; the
distal one only without an access: the catheter then comes in through it,
and with one the crotch between the iliacs is wall); a sibling branch's
lumen; for a graft, the channel of each fenestration: its target's lumen
within the fenestration's radius) is split, around, along and through its
thickness, down to ``junction_piece``, and every piece still crossing is
left out. "Crossing" is measured with the lumen's signed distance
(``Centreline.signed_distances``): a piece whose centre lies further from
the lumen than its half-diagonal (or each of its 4 x 4 x 4 cells further than
a cell's) is clear; one with a point of its 3 x 3 x 3 grid or a cell's
centre inside crosses; any other is split until it is twice
``junction_piece`` small, then kept. The wall around an ostium is then within
``junction_piece`` of the ideal junction, and the other lumen's wall,
``thickness`` thick, covers what the cut left open. Nothing is built in
front of a vessel's open ends (where the catheter may come in), not even a
branch leaving there.

A graft is a thin-walled tube (``graft_thickness``) along its own
centreline inside the vessel it lines; its fenestrations are cut in its
wall as ostia are.

Walls are named for their lumen; for an access from above, the part of the
access vessel the shaft runs in (above the highest ostium of its branches,
by two of a branch's radii) is ``<vessel>_access``
(``catheter_navigation.scene_choice.access_wall_name``), so
that a check that leaves out the access's contacts leaves out only those.

Frames are built right-handed (radial, tangential, axial): a frame with
determinant -1 turned into a quaternion gives a wrong rotation without a
word, and every box ends up unrotated.
"""

import math
from dataclasses import dataclass

import numpy as np

from catheter_kinematics.model import rotation_from_quaternion
from catheter_navigation.centreline import Centreline
from catheter_navigation.lumen import scene_lumens
from catheter_navigation.scene_choice import access_wall_name
from catheter_navigation.vessel_map import perpendicular_basis

EPSILON = 1e-9  # m: how far into a lumen a piece may touch without crossing it
RING_RAY_LEAD = 0.01  # m: rays through a ring start this far in front of it (beyond its thickness)
RING_TOLERANCE = 2e-5  # m a ring's frustum may stand off the lumen between the centreline's points it spans
SIGNED_CHUNK = 2048   # points per signed-distance call: close together, so few segments are near them


@dataclass(frozen=True)
class WallPiece:
    wall: str            # lumen or ring name from the scene (``<vessel>_access``: see access_wall_name)
    kind: str            # 'box' or 'capsule' (MuJoCo geom type)
    size: tuple          # MuJoCo geom size: box half-extents (3), capsule (radius, half-length)
    pos: tuple           # m, catheter_base
    quat: tuple          # (w, x, y, z), unit, a right-handed rotation (det +1)


@dataclass(frozen=True)
class WallSettings:
    thickness: float = 0.004      # m, radial thickness of a vessel wall (1 mm walls leak in MuJoCo; 4 mm hold)
    staves: int = 20              # boxes around a vessel's circumference (16-24 work)
    ring_length: float = 0.006    # m, length of one ring of staves along the centreline (4-8 mm work)
    overlap: float = 0.08         # fraction each box overlaps its neighbours
    ring_thickness: float = 0.002  # m along a ring's normal (the scene's rings)
    ring_boxes: int = 24          # boxes around one of the scene's rings
    junction_piece: float = 0.001  # m: the smallest piece an ostium is cut with (the largest gap it leaves)
    graft_thickness: float = 0.002  # m, a graft's wall (a pushed catheter stays inside: test_curved_walls)


def _access_start(scene, line):
    """The arc length along the access vessel (from above) past which its wall is the access's: above the
    highest ostium of its target branches (of all its branches if none is a target) by two of that
    branch's radii; 0 (all of it) if it has none."""
    own = [b for b in scene.branches if b.parent == scene.access]
    start = 0.0
    for branch in [b for b in own if b.target] or own:
        foot, _ = line.project(branch.point(branch.ostium)[None, :])
        start = max(start, float(foot[0]) + 2.0 * branch.radius)
    return start


def _connected(lumen, other):
    """Whether ``other``'s lumen opens into ``lumen``'s wall: parent, child or sibling branch (grafts: their
    fenestrations only)."""
    if other.name == lumen.name or 'graft' in (lumen.kind, other.kind):
        return False
    return other.parent == lumen.name or lumen.parent == other.name or bool(lumen.parent and
                                                                            other.parent == lumen.parent)


class _Cutter:
    """A lumen as it cuts a wall (with ``hole``: only within that radius of its centreline, a fenestration's
    channel). :meth:`signed` is its signed distance, near the points only: the centreline's segments
    further than ``horizon`` from a chunk of points are left out, so a value is exact below ``horizon`` and
    ``horizon`` at least above it (a whole centreline per point costs seconds for a scene's walls)."""

    def __init__(self, name, line, hole=None):
        self.name, self.line, self.hole = name, line, hole
        self._middles = (line.points[:-1] + line.points[1:]) / 2.0
        self._reach = line.segment_lengths / 2.0 + np.maximum(line.radii[:-1], line.radii[1:])

    def signed(self, points, horizon):
        """(M,) m: negative inside, the distance outside (``min(value, horizon)``)."""
        points = np.asarray(points, float).reshape(-1, 3)
        out = np.full(len(points), float(horizon))
        line = self.line
        for i in range(0, len(points), SIGNED_CHUNK):
            chunk = points[i:i + SIGNED_CHUNK]
            low, high = chunk.min(axis=0), chunk.max(axis=0)
            apart = np.linalg.norm(np.maximum(0.0, np.maximum(low - self._middles, self._middles - high)), axis=1)
            near = np.nonzero(apart - self._reach < horizon)[0]
            if not len(near):
                continue
            best = np.full(len(chunk), np.inf)
            for run in np.split(near, np.nonzero(np.diff(near) > 1)[0] + 1):   # contiguous runs of segments
                part = Centreline(line.points[run[0]:run[-1] + 2], line.radii[run[0]:run[-1] + 2])
                signed = part.signed_distances(chunk)
                if self.hole is not None:
                    signed = np.maximum(signed, part.project(chunk)[1] - self.hole)
                best = np.minimum(best, signed)
            out[i:i + SIGNED_CHUNK] = np.minimum(best, horizon)
        return out


def _lumen_cutter(scene, lumen, reach=1.0):
    """A vessel's lumen goes on ``reach`` m beyond its proximal end (the aorta up the thorax, where the
    stage of an access from above comes in), and beyond its distal end only without an access (the
    catheter then comes in along catheter_base +z through it; with one, the iliacs leave there and the
    crotch between them is wall)."""
    line = lumen.centreline
    if lumen.kind != 'vessel':
        return _Cutter(lumen.name, line)
    points = [line.points, line.points[-1:] + reach * line.axes[-1]]
    radii = [line.radii, line.radii[-1:]]
    if not scene.access:
        points.insert(0, line.points[:1] - reach * line.axes[0])
        radii.insert(0, line.radii[:1])
    return _Cutter(lumen.name, Centreline(np.concatenate(points), np.concatenate(radii)))


def _fenestration_cutter(target, hole):
    """The channel through a fenestration: the target branch's lumen within the hole's radius of its centreline."""
    return _Cutter(hole.target, target, hole.radius)


def _wall_of(scene, lumen, settings):
    """(thickness, cutters) of a lumen's wall: a graft's cut by its fenestrations, any other by its connected lumens."""
    if lumen.kind == 'graft':
        graft = next(g for g in scene.grafts if g.name == lumen.name)
        branches = {b.name: b for b in scene.branches}
        return settings.graft_thickness, [_fenestration_cutter(branches[h.target].centreline, h)
                                          for h in graft.fenestrations]
    return settings.thickness, [_lumen_cutter(scene, other) for other in scene_lumens(scene)
                                if _connected(lumen, other)]


def _turned(vector, old, new):
    """``vector`` turned by the least rotation that takes the unit ``old`` to the unit ``new``."""
    axis = np.cross(old, new)
    sine, cosine = float(np.linalg.norm(axis)), float(np.dot(old, new))
    if sine < 1e-12:
        return vector
    axis /= sine
    turned = vector * cosine + np.cross(axis, vector) * sine + axis * np.dot(axis, vector) * (1.0 - cosine)
    turned -= np.dot(turned, new) * new
    return turned / np.linalg.norm(turned)


def _segment_frames(line):
    """Right-handed frames (normal, binormal, tangent) of each segment of ``line``, (K, 3, 3), carried along
    the curve without twist from ``Centreline.frame_at(0)``."""
    normal = line.frame_at(0.0)[:, 0]
    frames = []
    for k, axis in enumerate(line.axes):
        if k:
            normal = _turned(normal, line.axes[k - 1], axis)
        frames.append(np.column_stack([normal, np.cross(axis, normal), axis]))
    return np.array(frames)


def merged_centreline(line, longest=math.inf, tolerance=None):
    """``line`` with runs of its points merged into one segment, up to ``longest`` m, where the lumen
    between them stays within ``tolerance`` (m, default RING_TOLERANCE) of the merged segment's: the same
    lumen to that tolerance, with fewer segments (a finely sampled centreline costs every query per point).
    The end segments stay as they are (their tangents set the planes of the lumen's ends)."""
    tolerance = RING_TOLERANCE if tolerance is None else tolerance
    points, radii, arc = line.points, line.radii, line.arc
    last = len(points) - 2   # the end segments stay: their tangents set the ends' planes
    kept, i = [0], 0
    while i < len(points) - 1:
        j = i + 1
        while 0 < i and j < last and arc[j + 1] - arc[i] <= longest * (1.0 + 1e-9):
            inner = slice(i + 1, j + 1)
            chord = points[j + 1] - points[i]
            f = (arc[inner] - arc[i]) / (arc[j + 1] - arc[i])
            off = np.linalg.norm(points[inner] - points[i] - f[:, None] * chord, axis=1)
            taper = np.abs(radii[inner] - radii[i] - f * (radii[j + 1] - radii[i]))
            if np.max(off + taper) > tolerance:
                break
            j += 1
        kept.append(j)
        i = j
    return Centreline(points[kept], radii[kept]) if len(kept) < len(points) else line


def _ring_line(line, settings):
    """The centreline the rings are built on (and the survey's rays are cast from), with its segments' frames:
    the centreline's points merged into rings up to ``ring_length`` long where the lumen between them stays
    within ``RING_TOLERANCE`` of the ring (a finely sampled centreline would give as many short rings), and
    runs longer than that split evenly."""
    rings = merged_centreline(line, settings.ring_length).resampled(settings.ring_length)
    return rings, _segment_frames(rings)


def _plane_reach(p0, d, offsets, point, normal):
    """x (..., corners) along each stave's direction ``d`` from ``p0`` at which its line through each corner
    offset meets the plane through ``point`` with ``normal``."""
    return (np.einsum('...j,...j->...', point - p0, normal)[..., None]
            - np.einsum('...cj,...j->...c', offsets, normal)) / np.einsum('...j,...j->...', d, normal)[..., None]


def _lumen_staves(line, thickness, settings):
    """Every stave along a centreline before the ostia are cut: centres (n, 3), frames (n, 3, 3),
    half-extents (n, 3), and the arc length of each one's ring middle (n,)."""
    rings, frames = _ring_line(line, settings)
    n = settings.staves
    azimuths = 2.0 * math.pi * np.arange(n) / n
    around = (np.cos(azimuths)[None, :, None] * frames[:, None, :, 0]
              + np.sin(azimuths)[None, :, None] * frames[:, None, :, 1])            # (K, n, 3)
    axes, lengths = frames[:, :, 2], rings.segment_lengths
    r0, r1 = rings.radii[:-1], rings.radii[1:]
    # along the wall: the inner face's middle line from the start radius to the end radius (tilted on a taper)
    d = lengths[:, None, None] * axes[:, None, :] + (r1 - r0)[:, None, None] * around
    d /= np.linalg.norm(d, axis=2)[..., None]
    radial = around - np.einsum('knj,knj->kn', around, d)[..., None] * d
    radial /= np.linalg.norm(radial, axis=2)[..., None]
    tangential = np.cross(d, radial)
    p0 = rings.points[:-1, None, :] + r0[:, None, None] * around
    p1 = rings.points[1:, None, :] + r1[:, None, None] * around
    half_width = (np.maximum(r0, r1) + thickness) * math.tan(math.pi / n) * (1.0 + settings.overlap)
    side = half_width[:, None, None] * tangential
    offsets = np.stack([-side, side, thickness * radial - side, thickness * radial + side], axis=2)   # (K, n, 4, 3)
    inner, outer = slice(0, 2), slice(2, 4)
    extra = settings.overlap / 2.0 * lengths[:, None]
    K = len(lengths)
    start, end = np.zeros((K, n)), np.zeros((K, n))
    # the open ends: every corner on or within the end plane
    start[0] = _plane_reach(p0[0], d[0], offsets[0], rings.points[0], axes[0]).max(axis=1)
    end[-1] = _plane_reach(p0[-1], d[-1], offsets[-1], rings.points[-1], axes[-1]).min(axis=1)
    if K > 1:
        # between rings: both staves reach the plane bisecting them at every corner, the outer face beyond it
        point = (p1[:-1] + p0[1:]) / 2.0
        normal = d[:-1] + d[1:]
        normal /= np.linalg.norm(normal, axis=2)[..., None]
        before = _plane_reach(p0[:-1], d[:-1], offsets[:-1], point, normal)
        end[:-1] = np.maximum(before[..., inner].max(axis=2), before[..., outer].max(axis=2) + extra[:-1])
        after = _plane_reach(p0[1:], d[1:], offsets[1:], point, normal)
        start[1:] = np.minimum(after[..., inner].min(axis=2), after[..., outer].min(axis=2) - extra[1:])
    end = np.maximum(end, start + 1e-5)
    centres = p0 + ((start + end) / 2.0)[..., None] * d + thickness / 2.0 * radial
    rotations = np.stack([radial, tangential, d], axis=3)
    halves = np.stack([np.full((K, n), thickness / 2.0), np.broadcast_to(half_width[:, None], (K, n)),
                       (end - start) / 2.0], axis=2)
    arcs = np.repeat(rings.arc[:-1] + lengths / 2.0, n)
    return centres.reshape(-1, 3), rotations.reshape(-1, 3, 3), halves.reshape(-1, 3), arcs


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


def _box_corners(centres, rotations, halves):
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    return centres[:, None, :] + np.einsum('nij,nkj->nki', rotations, signs[None, :, :] * halves[:, None, :])



# a piece's 3 x 3 x 3 grid of points (in half-extents), which decides whether it crosses a lumen
_GRID = np.array([[a, b, c] for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)], dtype=float)
_CORNERS = np.all(np.abs(_GRID) == 1.0, axis=1)
# the centres of its 4 x 4 x 4 cells: clear of a lumen if each is further from it than a cell's half-diagonal
_CELLS = np.array([[a, b, c] for a in (-0.75, -0.25, 0.25, 0.75) for b in (-0.75, -0.25, 0.25, 0.75)
                   for c in (-0.75, -0.25, 0.25, 0.75)])


def _cut_ostia(boxes, cutters, settings):
    """Split the staves crossing a cutting lumen down to ``junction_piece``; leave out whatever still crosses.

    A piece whose centre is further from a lumen than its half-diagonal is clear of it; one with a grid
    point or a cell's centre inside it crosses; one with each of its 4 x 4 x 4 cells' centres further from
    it than a cell's half-diagonal is clear; one in between is split until it is twice ``junction_piece``
    small, then kept.
    """
    centres, rotations, halves = boxes
    kept = []
    for _ in range(64):
        if not len(centres):
            break
        crossing = np.zeros(len(centres), bool)
        unsure = np.zeros(len(centres), bool)
        inside = np.zeros(len(centres), bool)
        reach = np.linalg.norm(halves, axis=1)
        for cutter in cutters:
            horizon = float(np.max(reach)) + EPSILON
            near = np.nonzero(cutter.signed(centres, horizon) < reach)[0]   # the only pieces that can cross it
            if not len(near):
                continue
            grid = centres[near, None, :] + np.einsum('nij,gnj->ngi', rotations[near],
                                                      _GRID[:, None, :] * halves[None, near, :])
            signed = cutter.signed(grid, horizon).reshape(len(near), len(_GRID))
            hit = np.any(signed < -EPSILON, axis=1)
            crossing[near] |= hit
            doubt = near[~hit]
            if len(doubt):
                cells = centres[doubt, None, :] + np.einsum('nij,gnj->ngi', rotations[doubt],
                                                            _CELLS[:, None, :] * halves[None, doubt, :])
                apart = cutter.signed(cells, horizon).reshape(len(doubt), len(_CELLS))
                crossing[doubt] |= np.any(apart < -EPSILON, axis=1)
                unsure[doubt] |= np.any(apart < reach[doubt, None] / 4.0, axis=1)
            inside[near] |= np.all(signed[:, _CORNERS] < -EPSILON, axis=1)
        small = np.max(halves, axis=1) <= settings.junction_piece / 2.0
        # a piece no point of whose two grids is in a lumen stops at twice junction_piece: kept, it leaves
        # no gap, and its 0.5 mm grid keeps it out of a lumen as a 1 mm piece's 3 x 3 x 3 grid does
        kept_whole = np.max(halves, axis=1) <= settings.junction_piece
        keep = ~crossing & (~unsure | kept_whole)
        kept.append((centres[keep], rotations[keep], halves[keep]))
        # Split the others still larger than junction_piece across their longest side (the radial
        # one too: a lumen crosses a wall obliquely, and a whole-thickness column would leave a pocket).
        splittable = ~keep & ~inside & ~small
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


def _frames(axis, azimuths):
    """Right-handed frames (radial, tangential, axial) around ``axis``, shape (n, 3, 3), columns the axes."""
    e1, e2 = perpendicular_basis(axis)
    radial = np.cos(azimuths)[:, None] * e1 + np.sin(azimuths)[:, None] * e2
    tangential = np.cross(axis, radial)
    return np.stack([radial, tangential, np.broadcast_to(axis, radial.shape)], axis=2)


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
    """The scene's static walls as convex pieces (vessels, then branches, grafts, rings), the ostia open."""
    pieces = []
    for lumen in scene_lumens(scene):
        thickness, cutters = _wall_of(scene, lumen, settings)
        *boxes, arcs = _lumen_staves(lumen.centreline, thickness, settings)
        parts = [(lumen.name, np.ones(len(arcs), bool))]
        if scene.access_from_above and lumen.name == scene.access:
            access = arcs > _access_start(scene, lumen.centreline)
            parts = [(lumen.name, ~access), (access_wall_name(scene), access)]
        for name, mine in parts:
            pieces += _pieces(name, _cut_ostia(tuple(b[mine] for b in boxes), cutters, settings))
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


def _ray_directions(rings, frames, s_values, azimuths):
    """(rows, around, 3): outwards from the centreline at each s, in the frame of the ring there."""
    segment = np.clip(np.searchsorted(rings.arc, s_values, side='right') - 1, 0, len(frames) - 1)
    f = frames[segment]
    return (np.cos(azimuths)[None, :, None] * f[:, None, :, 0] + np.sin(azimuths)[None, :, None] * f[:, None, :, 1])


def wall_survey(scene, pieces, settings=WallSettings(), spacing=0.0005):
    """Cast rays outwards from every lumen's centreline onto a grid over its wall (``spacing`` m apart).

    Returns, per lumen, the grid's arc lengths (m), its azimuths (rad) in
    the rings' frames, and per ray how far (m) beyond the lumen surface it
    meets the first piece and how far it goes before it passes into a
    connected lumen (an ostium, a fenestration); inf when that does not
    happen within the wall's thickness. A ray that meets neither leaves
    through a hole.
    """
    import mujoco
    model, data = walls_model(pieces)
    survey = {}
    for lumen in scene_lumens(scene):
        thickness, cutters = _wall_of(scene, lumen, settings)
        line = lumen.centreline
        steps = np.linspace(0.0, thickness, max(2, math.ceil(thickness / 0.0002) + 1))
        n_around = max(16, math.ceil(2.0 * math.pi * float(np.max(line.radii)) / spacing))
        azimuths = 2.0 * math.pi * np.arange(n_around) / n_around
        s_values = np.arange(spacing / 2.0, line.length, spacing)
        directions = _ray_directions(*_ring_line(line, settings), s_values, azimuths)
        centres = line.at(s_values)
        radii = line.radius_at(s_values)
        reaches = np.full((len(s_values), n_around), np.inf)
        for cutter in cutters:
            near = np.nonzero(cutter.signed(centres, float(np.max(radii)) + thickness + EPSILON)
                            < radii + thickness)[0]   # the rows this lumen can reach
            for chunk in np.array_split(near, max(1, len(near) // 16)):
                samples = (centres[chunk, None, None, :] + (radii[chunk, None, None, None] * (1.0 + 1e-6)
                           + steps[None, None, :, None]) * directions[chunk, :, None, :])
                inside = (cutter.signed(samples, 1e-3) < 0.0).reshape(samples.shape[:3])
                first = np.where(inside.any(axis=2), steps[np.argmax(inside, axis=2)], np.inf)
                reaches[chunk] = np.minimum(reaches[chunk], first)
        beyond = np.full(reaches.shape, np.inf)
        geom = np.zeros(n_around, np.int32)
        distance = np.zeros(n_around)
        for i in range(len(s_values)):
            if np.all(reaches[i] == 0.0):
                continue
            cutoff = radii[i] + thickness
            mujoco.mj_multiRay(model, data, centres[i], np.ascontiguousarray(directions[i]).reshape(-1), None,
                               True, -1, geom, distance, None, n_around, cutoff + 1e-6)
            hit = (geom >= 0) & (distance <= cutoff)
            beyond[i, hit] = np.maximum(distance[hit] - radii[i], 0.0)
        survey[lumen.name] = (s_values, azimuths, beyond, reaches)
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
    """Raise ValueError naming the lumen (or ring) and the place if its wall has a gap the catheter could pass."""
    survey = wall_survey(scene, pieces, settings, spacing=min(0.0005, catheter_diameter / 4.0))
    lumens = {lumen.name: lumen for lumen in scene_lumens(scene)}
    for name, (s_values, azimuths, beyond, reaches) in survey.items():
        line = lumens[name].centreline
        spacing = s_values[1] - s_values[0] if len(s_values) > 1 else line.length
        for cells in _components(np.isinf(beyond) & np.isinf(reaches)):
            rows, columns = cells[:, 0], cells[:, 1]
            height = (rows.max() - rows.min() + 1) * spacing
            used = np.unique(columns)
            gaps = np.diff(np.concatenate([used, [used[0] + len(azimuths)]]))
            arc = 2.0 * math.pi * float(np.max(line.radius_at(s_values[rows]))) / len(azimuths)
            width = (len(azimuths) - gaps.max() + 1) * arc   # the columns spanned, wrapping around
            if min(height, width) > catheter_diameter:
                i, j = cells[len(cells) // 2]
                s = s_values[[i]]
                direction = _ray_directions(*_ring_line(line, settings), s, azimuths[[j]])[0, 0]
                point = line.at(s)[0] + float(line.radius_at(s[0])) * direction
                raise ValueError(f'{name}: gap of {min(height, width) * 1e3:.1f} mm at {s[0] * 1e3:.0f} mm '
                                 f'along it, azimuth {math.degrees(azimuths[j]):.0f} deg '
                                 f'({", ".join(f"{x * 1e3:.0f}" for x in point)}) mm')
    if scene.rings:
        _check_rings(scene, pieces, *walls_model(pieces))

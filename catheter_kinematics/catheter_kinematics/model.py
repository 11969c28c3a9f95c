"""Constant-curvature kinematics of the multi-segment catheter (no rclpy).

Configuration ``q = (u_1, v_1, u_2, v_2, ...)``: the bending vector of each
segment, ``b_i = theta_i (cos phi_i, sin phi_i)`` in rad, in the segment's
own base frame. A segment's transform is written with the rotation vector
``w = (-v, u, 0)`` (axis ``(-sin phi, cos phi, 0)``, angle theta), so that

    R = Rz(phi) Ry(theta) Rz(-phi) = I + a(s) [w]x + c(s) [w]x^2
    p = l (u c(s), v c(s), a(s))

with ``s = theta^2``, ``a = sin(theta)/theta`` and ``c = (1 - cos theta)/theta^2``.
Both are smooth functions of s (series below a small s), so the transform and
its derivatives are exact and smooth through the straight pose, where phi is
undefined. Frames: ``catheter_base`` has z along the straight catheter; the
base frame of segment i is the tip frame of segment i-1 turned by the
segment's offset about z (45 deg for segment 2 by default).

An insertion stage is a translation along base z ahead of the first
segment: ``forward_kinematics(q, insertion=d)`` takes it (its own limits
are in ``insertion.py``).
"""

from __future__ import annotations

import math

import numpy as np

from .robot import RobotDescription

__all__ = [
    'CatheterModel',
    'bend_coefficients',
    'pose_from_quaternion',
    'quaternion_from_rotation',
    'quaternions_from_rotations',
    'rotation_from_quaternion',
    'rot_z',
    'rotation_about',
    'segment_transform',
]

# Below this theta^2 (theta < 0.1 rad) the coefficients come from their Taylor
# series: the closed forms lose digits to cancellation there, the series (to
# s^4) is exact to double precision.
_SERIES_BELOW = 1e-2


def bend_coefficients(s: float) -> tuple[float, float, float, float]:
    """``a, c`` of the segment transform and their derivatives ``da/ds, dc/ds``.

    Parameters
    ----------
    s : float
        theta^2 = u^2 + v^2, in rad^2, >= 0.

    Plain floats and ``math``: the control path calls this per segment, where
    numpy's per-call overhead on tiny arrays would dominate.
    """
    if s < _SERIES_BELOW:
        # Taylor series to s^4, Horner form
        return (1 + s * (-1 / 6 + s * (1 / 120 + s * (-1 / 5040 + s / 362880))),
                0.5 + s * (-1 / 24 + s * (1 / 720 + s * (-1 / 40320 + s / 3628800))),
                -1 / 6 + s * (1 / 60 + s * (-1 / 1680 + s / 90720)),
                -1 / 24 + s * (1 / 360 + s * (-1 / 13440 + s / 907200)))
    theta = math.sqrt(s)
    sin, cos = math.sin(theta), math.cos(theta)
    a = sin / theta
    c = (1 - cos) / s
    return a, c, (cos - a) / (2 * s), (a - 2 * c) / (2 * s)


def rot_z(angle: float) -> np.ndarray:
    """Homogeneous 4x4 rotation about z by ``angle`` rad."""
    ca, sa = np.cos(angle), np.sin(angle)
    return np.array([[ca, -sa, 0, 0], [sa, ca, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=float)


def rotation_about(axis, angle: float) -> np.ndarray:
    """3x3 rotation about the unit vector ``axis`` by ``angle`` rad (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def quaternion_from_rotation(R: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w), w >= 0, of a 3x3 rotation matrix."""
    R = np.asarray(R, dtype=float)
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    # Shepperd's method: divide by the largest of the four candidates
    candidates = [trace, R[0, 0], R[1, 1], R[2, 2]]
    i = int(np.argmax(candidates))
    if i == 0:
        w = np.sqrt(1 + trace) / 2
        x, y, z = (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)
    elif i == 1:
        x = np.sqrt(1 + 2 * R[0, 0] - trace) / 2
        w, y, z = (R[2, 1] - R[1, 2]) / (4 * x), (R[0, 1] + R[1, 0]) / (4 * x), (R[0, 2] + R[2, 0]) / (4 * x)
    elif i == 2:
        y = np.sqrt(1 + 2 * R[1, 1] - trace) / 2
        w, x, z = (R[0, 2] - R[2, 0]) / (4 * y), (R[0, 1] + R[1, 0]) / (4 * y), (R[1, 2] + R[2, 1]) / (4 * y)
    else:
        z = np.sqrt(1 + 2 * R[2, 2] - trace) / 2
        w, x, y = (R[1, 0] - R[0, 1]) / (4 * z), (R[0, 2] + R[2, 0]) / (4 * z), (R[1, 2] + R[2, 1]) / (4 * z)
    q = np.array([x, y, z, w])
    q /= np.linalg.norm(q)
    if q[3] < 0:
        q = -q
    return tuple(float(c) for c in q)


def rotation_from_quaternion(x: float, y: float, z: float, w: float) -> np.ndarray:
    """The 3x3 rotation matrix of a unit quaternion (x, y, z, w): the inverse of quaternion_from_rotation."""
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


# How far from 1 the norm of a received orientation may be (a message's float64s, rounded by
# whoever wrote them), before it is no rotation at all.
QUATERNION_TOLERANCE = 1e-3


def pose_from_quaternion(position, quaternion, tolerance: float = QUATERNION_TOLERANCE) -> np.ndarray:
    """The 4x4 pose of a ``position`` (m) and a unit ``quaternion`` (x, y, z, w), as a message carries them.

    The quaternion is normalised. Raises ValueError saying why they are no
    pose: not finite, or a quaternion whose norm is more than ``tolerance``
    from 1.
    """
    p = np.asarray(position, dtype=float)
    q = np.asarray(quaternion, dtype=float)
    if p.shape != (3,) or q.shape != (4,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
        raise ValueError(f'the pose {p.tolist()}, {q.tolist()} is not finite')
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > tolerance:
        raise ValueError(f'the orientation {q.tolist()} is no unit quaternion (norm {norm:.4g})')
    pose = np.eye(4)
    pose[:3, :3] = rotation_from_quaternion(*(q / norm))
    pose[:3, 3] = p
    return pose


def quaternions_from_rotations(rotations):
    """:func:`quaternion_from_rotation` of many rotation matrices (N, 3, 3) at once: (N, 4), (x, y, z, w).

    Vectorised for sim_node's physical backbone, a frame per link 100 times a second.
    """
    R = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    d0, d1, d2 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    # 4 q_i^2 for i = w, x, y, z; divide by the largest, as quaternion_from_rotation does
    squares = np.stack([1 + d0 + d1 + d2, 1 + d0 - d1 - d2, 1 - d0 + d1 - d2, 1 - d0 - d1 + d2], axis=1)
    largest = np.argmax(squares, axis=1)
    root = np.sqrt(np.maximum(squares[np.arange(len(R)), largest], 1e-300))  # 2 |q_largest|
    zy, yz = R[:, 2, 1] - R[:, 1, 2], R[:, 2, 1] + R[:, 1, 2]
    xz, zx = R[:, 0, 2] - R[:, 2, 0], R[:, 0, 2] + R[:, 2, 0]
    yx, xy = R[:, 1, 0] - R[:, 0, 1], R[:, 1, 0] + R[:, 0, 1]
    candidates = np.stack([
        np.stack([zy, xz, yx, root * root], axis=1),       # w largest: 4w (x, y, z, w)
        np.stack([root * root, xy, zx, zy], axis=1),       # x largest: 4x (x, y, z, w)
        np.stack([xy, root * root, yz, xz], axis=1),       # y largest
        np.stack([zx, yz, root * root, yx], axis=1),       # z largest
    ], axis=1)[np.arange(len(R)), largest] / (2 * root[:, None])
    q = candidates / np.linalg.norm(candidates, axis=1, keepdims=True)
    return np.where(q[:, 3:4] < 0, -q, q)


def _segment_rows(u: float, v: float, length: float, derivatives: bool):
    """One segment's transform (and d/du, d/dv) as nested lists, element by element.

    R = I + a [w]x + c [w]x^2 with [w]x = [[0, 0, u], [0, 0, v], [-u, -v, 0]];
    for x = u or v, ds/dx = 2x, so da/dx = 2x a', dc/dx = 2x c'.
    """
    s = u * u + v * v
    a, c, da, dc = bend_coefficients(s)
    cuv = c * u * v
    T = [[1 - c * u * u, -cuv, a * u, length * u * c],
         [-cuv, 1 - c * v * v, a * v, length * v * c],
         [-a * u, -a * v, 1 - c * s, length * a],
         [0.0, 0.0, 0.0, 1.0]]
    if not derivatives:
        return T, None
    D = []
    for x, is_u in ((u, 1.0), (v, 0.0)):
        is_v = 1.0 - is_u
        xa, xc = 2 * x * da, 2 * x * dc
        r01 = -xc * u * v - c * (v * is_u + u * is_v)
        r02 = xa * u + a * is_u
        r12 = xa * v + a * is_v
        D.append([[-xc * u * u - 2 * c * u * is_u, r01, r02, length * (xc * u + c * is_u)],
                  [r01, -xc * v * v - 2 * c * v * is_v, r12, length * (xc * v + c * is_v)],
                  [-r02, -r12, -xc * s - 2 * c * x, length * xa],
                  [0.0, 0.0, 0.0, 0.0]])
    return T, D


def _segments(q, lengths, derivatives: bool = False):
    """Transforms (n, 4, 4) of all segments, and if asked d/d(u, v) (n, 2, 4, 4)."""
    flat = np.asarray(q, dtype=float).tolist()
    rows = [_segment_rows(flat[2 * k], flat[2 * k + 1], length, derivatives)
            for k, length in enumerate(lengths)]
    T = np.array([r[0] for r in rows])
    return (T, np.array([r[1] for r in rows])) if derivatives else T


def segment_transform(u: float, v: float, length: float) -> np.ndarray:
    """4x4 transform from a segment's base frame to its tip frame.

    Parameters
    ----------
    u, v : float
        Bending vector in rad (segment base frame); +u bends towards +x.
    length : float
        Arc length in m.
    """
    return np.array(_segment_rows(float(u), float(v), float(length), False)[0])


class CatheterModel:
    """Kinematics of one robot description: forward kinematics, Jacobian, tendon map.

    Build it once (it precomputes the offsets and the tendon matrix) and call
    its methods with a configuration ``q`` of shape ``(2 * n_segments,)``.
    """

    def __init__(self, robot: RobotDescription):
        self.robot = robot
        self.n_segments = robot.n_segments
        self.n_dof = 2 * robot.n_segments
        self.lengths = robot.array('length', of='segments')
        self._length_list = self.lengths.tolist()
        self.max_bend = robot.array('max_bend', of='segments')
        self.offsets = robot.array('offset', of='segments')
        self._offset_rotations = np.array([rot_z(o) for o in self.offsets])
        self._tip_correction = rot_z(-float(np.sum(self.offsets)))  # see tip_pose
        self.tendon_matrix = tendon_matrix(robot)
        # racks -> configuration; the matrix has full column rank (checked by
        # the robot description), so this is the exact inverse for a square
        # map and the least-squares one for redundant actuators.
        self.tendon_matrix_inverse = np.linalg.pinv(self.tendon_matrix)
        # the pretension band of each rack (see tendon_loads)
        gains = robot.array('gain')
        self._stretch = robot.array('pretension_stretch')
        self._banded = (self._stretch > 0) & (gains < 1)
        g = np.where(self._banded, gains, 0.0)
        self._band = np.where(self._banded, self._stretch * (1 + g) / (1 - g), 0.0)   # m of rack
        self._band_slope = 2.0 / (1.0 + g)

    # -- configuration helpers -------------------------------------------

    def check_configuration(self, q) -> np.ndarray:
        """``q`` as a float array of the right shape; ValueError otherwise."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n_dof,):
            raise ValueError(f'configuration: expected {self.n_dof} values, got shape {q.shape}')
        if not np.all(np.isfinite(q)):
            raise ValueError('configuration: not finite')
        return q

    def bend_angles(self, q) -> np.ndarray:
        """theta_i = |b_i| in rad, per segment."""
        b = np.asarray(q, dtype=float).reshape(-1, 2)
        return np.hypot(b[:, 0], b[:, 1])

    def within_bend_limits(self, q) -> np.ndarray:
        """``q`` with each segment's bending vector shortened to its bend limit where it is beyond it."""
        b = np.array(q, dtype=float).reshape(-1, 2)
        angles = np.hypot(b[:, 0], b[:, 1])
        scale = np.where(angles > self.max_bend, self.max_bend / np.maximum(angles, 1e-12), 1.0)
        return (b * scale[:, None]).ravel()

    def bend_towards(self, thetas, azimuth) -> np.ndarray:
        """The configuration that bends segment i by ``thetas[i]`` (rad) towards ``azimuth`` (rad, about base z).

        Each bending vector is in its own segment's frame, turned by the
        offsets up to it; with no torsion, "towards the azimuth" is the same
        direction of catheter_base for every segment.
        """
        thetas = np.asarray(thetas, dtype=float)
        frames = np.cumsum(self.offsets)
        return np.column_stack([thetas * np.cos(azimuth - frames), thetas * np.sin(azimuth - frames)]).ravel()

    def bend_planes(self, q) -> np.ndarray:
        """phi_i in rad in (-pi, pi], 0 for a straight segment."""
        b = np.asarray(q, dtype=float).reshape(-1, 2)
        # + 0.0 turns -0.0 into +0.0: arctan2 gives pi for (-0, -0) and -pi for (-0, u < 0).
        return np.arctan2(b[:, 1] + 0.0, b[:, 0] + 0.0)

    # -- forward kinematics ----------------------------------------------

    def segment_transforms(self, q) -> np.ndarray:
        """Base-to-tip transform of every segment, shape (n_segments, 4, 4)."""
        return _segments(q, self._length_list)

    def forward_kinematics(self, q, insertion: float = 0.0) -> np.ndarray:
        """Frames in ``catheter_base``: shape (n_segments + 1, 4, 4).

        ``frames[0]`` is the catheter's base (after the insertion stage, m
        along base z), ``frames[i]`` the tip frame of segment i (1-based), in
        which that segment's tendon angles are measured. Segment i's base
        frame is ``frames[i-1] @ rot_z(offset_i)``. The ``catheter_tip``
        frame is ``tip_pose``, not ``frames[-1]``.
        """
        T = self.segment_transforms(q)
        frames = np.empty((self.n_segments + 1, 4, 4))
        frame = np.eye(4)
        frame[2, 3] = insertion
        frames[0] = frame
        for k in range(self.n_segments):
            frame = frame @ self._offset_rotations[k] @ T[k]
            frames[k + 1] = frame
        return frames

    def tip_pose(self, q, insertion: float = 0.0) -> np.ndarray:
        """4x4 pose of ``catheter_tip`` in ``catheter_base``.

        ``catheter_tip`` is the last segment's tip frame turned back about
        its z by the sum of the segment offsets: the offsets only say how
        the tendons are routed, and without them the tip frame's x/y are the
        base's x/y when the catheter is straight (what an operator expects
        of "right" and "up" at the tip).
        """
        return self.forward_kinematics(q, insertion)[-1] @ self._tip_correction

    def backbone_points(self, q, points_per_segment: int = 10, insertion: float = 0.0) -> np.ndarray:
        """Points along the backbone arcs, base to tip, in m, ``catheter_base``.

        Returns shape ``(n_segments * points_per_segment + 1, 3)``: the base,
        then ``points_per_segment`` equally spaced points of each segment, the
        last one being that segment's tip.
        """
        if points_per_segment < 1:
            raise ValueError('points_per_segment must be >= 1')
        b = np.asarray(q, dtype=float).reshape(-1, 2).tolist()
        frames = self.forward_kinematics(q, insertion)
        fractions = np.arange(1, points_per_segment + 1) / points_per_segment
        points = [frames[0, :3, 3][None, :]]
        for k, ((u, v), length) in enumerate(zip(b, self._length_list)):
            # a part f of a constant-curvature arc is the arc of (f u, f v, f l)
            arc = np.array([_segment_rows(f * u, f * v, f * length, False)[0]
                            for f in fractions.tolist()])
            base = frames[k] @ self._offset_rotations[k]
            points.append(arc[:, :3, 3] @ base[:3, :3].T + base[:3, 3])
        return np.vstack(points)

    # -- differential kinematics -----------------------------------------

    def tip_jacobian(self, q) -> np.ndarray:
        """d(tip position)/dq, shape (3, 2 n_segments), in m/rad, base frame.

        Analytic; smooth through the straight pose. (An insertion stage
        would add the column (0, 0, 1).)
        """
        return self.tip_position_and_jacobian(q)[2]

    def tip_position_and_jacobian(self, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``catheter_tip`` rotation (3, 3), tip position (3,) and tip Jacobian (3, 2n), one pass."""
        T, dT = _segments(q, self._length_list, derivatives=True)
        n = self.n_segments
        # bases[k]: segment k's base frame in catheter_base
        bases = np.empty((n, 4, 4))
        frame = np.eye(4)
        for k in range(n):
            frame = frame @ self._offset_rotations[k]
            bases[k] = frame
            frame = frame @ T[k]
        tip = frame
        # rest[k]: the catheter tip seen from segment k's tip frame (homogeneous)
        rest = np.empty((n, 4))
        point = np.array([0.0, 0.0, 0.0, 1.0])
        for k in range(n - 1, -1, -1):
            rest[k] = point
            point = self._offset_rotations[k] @ (T[k] @ point)
        # d tip / d x_kj = R_base_k (dT_kj rest_k), columns ordered (u_1, v_1, u_2, ...)
        local = np.einsum('kjab,kb->kja', dT[:, :, :3, :], rest)
        J = np.einsum('kia,kja->ikj', bases[:, :3, :3], local).reshape(3, 2 * n)
        return tip[:3, :3] @ self._tip_correction[:3, :3], tip[:3, 3].copy(), J

    # -- tendon map ------------------------------------------------------

    def racks_from_configuration(self, q) -> np.ndarray:
        """Rack displacements (m, one per actuator) that hold configuration q.

        ``racks_from_loads(M q)``; without backlash compensation (see
        ``control.BacklashCompensator``).
        """
        return self.racks_from_loads(self.tendon_matrix @ np.asarray(q, dtype=float))

    def configuration_from_racks(self, racks) -> np.ndarray:
        """The configuration the rack displacements (m) imply: ``M^+ tendon_loads(racks)``."""
        return self.tendon_matrix_inverse @ self.tendon_loads(racks)

    def tendon_loads(self, racks) -> np.ndarray:
        """What the tendon map ``M`` sees of each rack (m): its displacement, and near straight more.

        A pair's tendons are pretensioned: while a rack is within ``w`` of
        straight both of them pull, the pair is twice as stiff, and the rack
        bends its segment ``2 / (1 + gain)`` times as far per mm; beyond, the
        let-out tendon is slack and the load is the displacement plus
        ``pretension_stretch`` ``e`` (towards it), where ``w = e (1 + g) / (1 - g)``
        makes the two meet. The identity where ``e`` is 0 or the gain is not
        below 1 (an inextensible tendon: no stretch to take up). Odd,
        continuous and increasing; never smaller than the displacement.
        """
        x = np.asarray(racks, dtype=float)
        if not self._banded.any():
            return x
        inside = np.abs(x) <= self._band
        loads = np.where(inside, x * self._band_slope, x + np.sign(x) * self._stretch)
        return np.where(self._banded, loads, x)

    def racks_from_loads(self, loads) -> np.ndarray:
        """The inverse of ``tendon_loads``: never further from 0 than the load, never faster."""
        y = np.asarray(loads, dtype=float)
        if not self._banded.any():
            return y
        inside = np.abs(y) <= self._band * self._band_slope
        racks = np.where(inside, y / self._band_slope, y - np.sign(y) * self._stretch)
        return np.where(self._banded, racks, y)


def tendon_matrix(robot: RobotDescription) -> np.ndarray:
    """Rack displacement per configuration, shape (n_actuators, 2 n_segments), m/rad.

    A tendon of segment j at local angle psi passes through every segment
    k <= j, where it sits at ``alpha = psi + (offsets k+1 .. j)`` of segment k's
    frame (no torsion: a tip frame keeps its base frame's angles) and at that
    segment's pitch radius ``r_k``. Bending segment k by ``(u_k, v_k)``
    shortens it by ``r_k (u_k cos alpha + v_k sin alpha)``; the rack moves that
    much times ``direction``, divided by ``gain`` for its own segment (the
    stretch under the pull that bends it). The blocks for k < j are the
    coupling: the distal racks follow a proximal bend so that the distal
    segment keeps its shape.

    A segment's ``carryover`` c_k is the share of the distal bends it takes
    on by itself: its pairs hold ``b_k - c_k sum_j>k R_kj b_j`` (R_kj turns
    segment j's bending vector into segment k's frame), the rest is the
    distal tendons' pull.
    """
    n = robot.n_segments
    cumulative = np.cumsum([s.offset for s in robot.segments])
    M = np.zeros((robot.n_actuators, 2 * n))
    for i, act in enumerate(robot.actuators):
        j = act.segment
        for k in range(j + 1):
            alpha = act.angle + cumulative[j] - cumulative[k]
            r = robot.segments[k].pitch_radius
            M[i, 2 * k] = r * np.cos(alpha)
            M[i, 2 * k + 1] = r * np.sin(alpha)
        M[i] *= act.direction
        M[i, 2 * j:2 * j + 2] /= act.gain
    held = np.eye(2 * n)   # configuration -> what each segment's own pairs hold
    for k, segment in enumerate(robot.segments):
        for j in range(k + 1, n):
            turn = cumulative[j] - cumulative[k]
            c, s = np.cos(turn), np.sin(turn)
            held[2 * k:2 * k + 2, 2 * j:2 * j + 2] = -segment.carryover * np.array([[c, -s], [s, c]])
    M = M @ held
    # cos(pi/2) is 6e-17, not 0: keep a rack exactly still when q is
    # exactly in its neutral direction
    M[np.abs(M) < 1e-15 * np.max(np.abs(M))] = 0.0
    return M

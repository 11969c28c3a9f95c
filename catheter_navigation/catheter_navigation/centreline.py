"""A vessel's lumen along a centreline: a polyline with a radius at each point; no rclpy.

The form centreline tools give (VMTK's centerlines with their
``MaximumInscribedSphereRadius``, 3D Slicer's "Extract centerline" curves
with their ``Radius``): points in order, the lumen's radius at each, the
radius varying linearly between them. The lumen is the union of the frusta
between consecutive points and a sphere at each point (which closes the
wedge a bend leaves between two frusta): the distances below are exact for
that union, and a straight vessel is a two-point centreline.

Every query is vectorised over points, (M, 3) m in the frame the points are
given in (``catheter_base``).
"""

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Centreline:
    points: np.ndarray    # (N, 3) m, N >= 2
    radii: np.ndarray     # (N,) m, > 0

    def __post_init__(self):
        points = np.asarray(self.points, dtype=float).reshape(-1, 3)
        radii = np.asarray(self.radii, dtype=float).reshape(-1)
        chords = np.diff(points, axis=0)
        lengths = np.linalg.norm(chords, axis=1)
        object.__setattr__(self, 'points', points)
        object.__setattr__(self, 'radii', radii)
        object.__setattr__(self, 'segment_lengths', lengths)
        object.__setattr__(self, 'axes', chords / np.where(lengths > 0, lengths, 1.0)[:, None])
        object.__setattr__(self, 'arc', np.concatenate([[0.0], np.cumsum(lengths)]))

    @classmethod
    def build(cls, rows, field):
        """A validated centreline from ``[[x, y, z, r], ...]`` (m); a ValueError names ``field`` and the point."""
        if not isinstance(rows, (list, tuple, np.ndarray)) or len(rows) < 2:
            raise ValueError(f'{field}: expected at least two points [x, y, z, r], got {rows!r}')
        values = []
        for i, row in enumerate(rows):
            try:
                v = np.asarray(row, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f'{field}[{i}]: expected [x, y, z, r] numbers, got {row!r}') from None
            if v.shape != (4,) or not np.all(np.isfinite(v)):
                raise ValueError(f'{field}[{i}]: expected 4 finite numbers [x, y, z, r], got {row!r}')
            if v[3] <= 0.0:
                raise ValueError(f'{field}[{i}]: radius {v[3]} is not positive')
            if values and np.linalg.norm(v[:3] - values[-1][:3]) == 0.0:
                raise ValueError(f'{field}[{i}]: repeats the point before it')
            values.append(v)
        values = np.array(values)
        line = cls(values[:, :3], values[:, 3])
        fold = line.first_fold()
        if fold is not None:
            raise ValueError(f'{field}[{fold}]: the lumen folds on itself: radius {line.radii[fold]:.4g} m is '
                             f'more than the centreline\'s radius of curvature {line.curvature_radius(fold):.4g} m')
        return line

    @property
    def length(self):
        return float(self.arc[-1])

    def rows(self):
        """``[[x, y, z, r], ...]`` (m), the form a scene file holds."""
        return np.column_stack([self.points, self.radii]).tolist()

    # -- along the curve ---------------------------------------------------

    def _segment(self, s):
        return np.clip(np.searchsorted(self.arc, s, side='right') - 1, 0, len(self.axes) - 1)

    def at(self, s):
        """The point(s) at arc length ``s`` (m); beyond either end along the end's tangent."""
        s = np.asarray(s, dtype=float)
        i = self._segment(s)
        point = self.points[i] + (s - self.arc[i])[..., None] * self.axes[i]
        return point

    def radius_at(self, s):
        """The lumen's radius (m) at arc length ``s``; the end radius beyond the ends."""
        return np.interp(s, self.arc, self.radii)

    def tangent_at(self, s):
        """The unit tangent at arc length ``s`` (the segment's axis there)."""
        return self.axes[self._segment(np.asarray(s, dtype=float))]

    def chord(self, s0, s1):
        """The unit direction from the point at ``s0`` to the point at ``s1``."""
        d = self.at(s1) - self.at(s0)
        return d / np.linalg.norm(d)

    def curvature_radius(self, i):
        """The radius (m) of the circle through points i-1, i, i+1 (inf at the ends and on a straight run)."""
        if i <= 0 or i >= len(self.points) - 1:
            return math.inf
        a, b, c = self.points[i - 1], self.points[i], self.points[i + 1]
        area2 = np.linalg.norm(np.cross(b - a, c - b))
        if area2 < 1e-15:
            return math.inf
        return float(np.linalg.norm(b - a) * np.linalg.norm(c - b) * np.linalg.norm(c - a) / (2.0 * area2))

    def first_fold(self):
        """The first point where the lumen folds on itself (its radius at least the local radius of
        curvature: the inner wall crosses itself), or None."""
        for i in range(1, len(self.points) - 1):
            if self.radii[i] >= self.curvature_radius(i):
                return i
        return None

    def resampled(self, spacing):
        """The same curve with points every ``spacing`` m at most (the ends and every corner kept)."""
        rows = [self.points[0]]
        radii = [self.radii[0]]
        for i, length in enumerate(self.segment_lengths):
            pieces = max(1, int(math.ceil(length / spacing - 1e-9)))
            for k in range(1, pieces + 1):
                f = k / pieces
                rows.append(self.points[i] + f * (self.points[i + 1] - self.points[i]))
                radii.append(self.radii[i] + f * (self.radii[i + 1] - self.radii[i]))
        return Centreline(np.array(rows), np.array(radii))

    def extended(self, reach=1.0):
        """The lumen continued ``reach`` m beyond both ends along their tangents at the end radii (a
        vessel's lumen as it goes on beyond what is modelled). Cached."""
        cached = self.__dict__.get('_extended')
        if cached is None or cached[0] != reach:
            points = np.vstack([self.points[0] - reach * self.axes[0], self.points, self.points[-1] + reach * self.axes[-1]])
            radii = np.concatenate([[self.radii[0]], self.radii, [self.radii[-1]]])
            cached = (reach, Centreline(points, radii))
            object.__setattr__(self, '_extended', cached)
        return cached[1]

    def frame_at(self, s):
        """A right-handed frame (columns: normal, binormal, tangent) at arc length ``s``, turned along
        the curve without twist from the start (parallel transport), so that neighbouring frames agree."""
        normal = _perpendicular(self.axes[0])
        target = int(self._segment(np.asarray(float(s))))
        for i in range(1, target + 1):
            normal = _transport(normal, self.axes[i - 1], self.axes[i])
        tangent = self.axes[target]
        return np.column_stack([normal, np.cross(tangent, normal), tangent])

    # -- points against the lumen ------------------------------------------

    def project(self, points):
        """(s, radial) of each point: the arc length of the nearest point of the polyline and the distance
        from it. Beyond an end (behind the first point, past the last) s runs on along the end's tangent
        (below 0, above ``length``) and radial is off that tangent line."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        rel = points[:, None, :] - self.points[None, :-1, :]                 # (M, K, 3)
        t = np.einsum('mkj,kj->mk', rel, self.axes)
        clamped = np.clip(t, 0.0, self.segment_lengths[None, :])
        off = np.linalg.norm(rel - clamped[..., None] * self.axes[None], axis=2)
        k = np.argmin(off, axis=1)
        rows = np.arange(len(points))
        along = t[rows, k]
        last = len(self.axes) - 1
        # beyond an end: on along the end's tangent line
        along = np.where((k == 0) & (along < 0.0), along, np.where(
            (k == last) & (along > self.segment_lengths[last]), along,
            np.clip(along, 0.0, self.segment_lengths[k])))
        radial = np.linalg.norm(rel[rows, k] - along[:, None] * self.axes[k], axis=1)
        return self.arc[k] + along, radial

    def signed_distances(self, points):
        """(M,) signed distance (m) of each point to the lumen's surface: negative inside."""
        return _signed_distances(np.asarray(points, dtype=float).reshape(-1, 3),
                                 self.points, self.radii, self.axes, self.segment_lengths)

    def depth_outside(self, points, clearance=0.0):
        """(M,) m each point lies beyond the lumen's surface (0 inside). ``clearance`` narrows the lumen
        by that much (the catheter's radius: the depth of its surface around a centreline point)."""
        return np.maximum(self.signed_distances(points) + clearance, 0.0)


def _signed_distances(points, vertices, radii, axes, lengths):
    """Signed distance to the union of frusta (vertex i to i+1) and spheres (at each vertex)."""
    rel = points[:, None, :] - vertices[None, :-1, :]                         # (M, K, 3)
    t = np.einsum('mkj,kj->mk', rel, axes)
    rho = np.sqrt(np.maximum(np.einsum('mkj,mkj->mk', rel, rel) - t * t, 0.0))
    r0, r1 = radii[:-1][None, :], radii[1:][None, :]
    length = lengths[None, :]
    # in the (t, rho) half-plane the frustum is the trapezoid (0,0) (L,0) (L,r1) (0,r0)
    slope = (r1 - r0) / length
    cos_slant = 1.0 / np.sqrt(1.0 + slope * slope)
    inside = (t >= 0.0) & (t <= length) & (rho <= r0 + slope * t)
    # inside: the nearest of its boundary lines; outside: the nearest of its boundary segments
    inner = np.maximum(np.maximum(-t, t - length), (rho - (r0 + slope * t)) * cos_slant)
    # the slant side from (0, r0) to (L, r1)
    ex, ey = length, r1 - r0
    u = np.clip((t * ex + (rho - r0) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
    slant = np.hypot(t - u * ex, rho - r0 - u * ey)
    cap0 = np.hypot(t, np.maximum(rho - r0, 0.0))
    cap1 = np.hypot(t - length, np.maximum(rho - r1, 0.0))
    outer = np.minimum(slant, np.minimum(np.where(t < 0.0, cap0, np.inf), np.where(t > length, cap1, np.inf)))
    frusta = np.where(inside, inner, outer)
    spheres = np.linalg.norm(points[:, None, :] - vertices[None, :, :], axis=2) - radii[None, :]
    return np.minimum(frusta.min(axis=1), spheres.min(axis=1))


def _perpendicular(axis):
    reference = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = reference - np.dot(reference, axis) * axis
    return e1 / np.linalg.norm(e1)


def _transport(vector, old_tangent, new_tangent):
    """``vector`` turned by the rotation that takes ``old_tangent`` to ``new_tangent`` (both unit)."""
    axis = np.cross(old_tangent, new_tangent)
    sine, cosine = np.linalg.norm(axis), float(np.dot(old_tangent, new_tangent))
    if sine < 1e-12:
        return vector
    axis /= sine
    angle = math.atan2(sine, cosine)
    # Rodrigues
    turned = (vector * math.cos(angle) + np.cross(axis, vector) * math.sin(angle)
              + axis * np.dot(axis, vector) * (1.0 - math.cos(angle)))
    turned -= np.dot(turned, new_tangent) * new_tangent
    return turned / np.linalg.norm(turned)

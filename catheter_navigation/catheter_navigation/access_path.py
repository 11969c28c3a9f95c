"""The way into the scene: the stage pushing the shaft along the access vessel's centreline; no rclpy.

The access path is the centreline the catheter follows from the stage:

- from the groin (``scene.access`` a branch, an iliac artery): up the
  access branch's centreline from its far end, a bend tangent to it and to
  the parent vessel's centreline (a cubic that keeps within 0.03 % of a
  circle of ``BEND_RADIUS`` between straight axes), then up the parent's
  centreline (the aorta);
- from above (``scene.access_from_above``: a vessel, the descending aorta):
  down that vessel's centreline from its proximal end, where the stage's
  ``catheter_base`` sits pointing +z down it.

Beyond either end the path goes on along the end's tangent. Insertion keeps
its meaning of every backend: the bending section's base is ``insertion``
metres along the path past ``catheter_base``'s origin (from the groin: past
the foot of the origin on the parent's centreline, counted along it once
past the bend; negative: behind it). The stage, ``shaft_length`` of catheter
behind the base, moves along the path, turned with it (its frame carried
along the path without twist, catheter_base's own at insertion 0); from the
groin it stops where the bend starts. The path gives the stage's pose and
a shape to start from (the chain laid along it); the walls decide the
shape from then on.

Without an access vessel the stage moves along ``catheter_base`` +z and the
catheter starts straight on it, as before.
"""

import math

import numpy as np

from catheter_kinematics.model import rotation_about
from catheter_navigation.centreline import Centreline

BEND_RADIUS = 0.03   # m: the path's bend between the centrelines (within 2 mm of them at 40 deg)
PATH_STEP = 0.0005   # m between the path's points


def _least_rotation(old, new):
    """The least rotation matrix that takes the unit ``old`` to the unit ``new``."""
    axis = np.cross(old, new)
    sine, cosine = float(np.linalg.norm(axis)), float(np.dot(old, new))
    if sine < 1e-12:
        return np.eye(3) if cosine > 0.0 else rotation_about(np.array([1.0, 0.0, 0.0]), math.pi)
    return rotation_about(axis / sine, math.atan2(sine, cosine))


def _samples(line, s0, s1):
    """Points of ``line`` from arc length s0 to s1 (either way), PATH_STEP apart at most, its own points
    between them and both ends kept (so the path's arc length is the line's)."""
    count = max(1, int(math.ceil(abs(s1 - s0) / PATH_STEP)))
    low, high = min(s0, s1), max(s0, s1)
    arcs = np.concatenate([np.linspace(low, high, count + 1), line.arc[(line.arc > low) & (line.arc < high)]])
    arcs = np.sort(arcs)
    arcs = arcs[np.concatenate([[True], np.diff(arcs) > 1e-9])]
    return line.at(arcs if s1 >= s0 else arcs[::-1])


class AccessPath:
    """Along the scene's access (its ``access``): up a branch from the groin into its parent, or down a
    vessel from above."""

    def __init__(self, scene, shaft_length):
        self.shaft_length = shaft_length
        self.from_above = bool(scene.access_from_above)
        if self.from_above:
            vessel = next(v for v in scene.vessels if v.name == scene.access)
            line = vessel.centreline
            points = _samples(line, line.length, 0.0)    # down from the proximal end (the stage's origin)
            zero = 0.0
            self.vessel_name = vessel.name
            self.stage_inside = float(line.radii[0])     # m the stage keeps from the vessel's distal end
            self.turn = 0.0
            stage_limit = line.length - self.stage_inside
        else:
            branch = next(b for b in scene.branches if b.name == scene.access)
            parent = next(v for v in scene.vessels if v.name == branch.parent).centreline
            inward = -branch.centreline.tangent_at(0.0)          # up the branch into its parent
            foot = float(parent.project(branch.origin[None, :])[0][0])
            self.turn = math.acos(float(np.clip(np.dot(inward, parent.tangent_at(foot)), -1.0, 1.0)))  # rad
            tangent = BEND_RADIUS * math.tan(self.turn / 2.0)    # m from the meeting point to the bend
            a, b = branch.centreline.at(tangent), parent.at(foot + tangent)
            ta, tb = -branch.centreline.tangent_at(tangent), parent.tangent_at(foot + tangent)
            # the cubic's levers of a circle through a and b turning from ta to tb (BEND_RADIUS between
            # straight axes; on curved ones the turn left between a and b)
            arc_turn = math.acos(float(np.clip(np.dot(ta, tb), -1.0, 1.0)))
            chord = float(np.linalg.norm(b - a))
            lever = (chord / 3.0 if arc_turn < 1e-6
                     else 4.0 / 3.0 * math.tan(arc_turn / 4.0) * chord / (2.0 * math.sin(arc_turn / 2.0)))
            t = np.linspace(0.0, 1.0, max(2, int(math.ceil(BEND_RADIUS * self.turn / PATH_STEP)) + 1))[:, None]
            controls = (a, a + lever * ta, b - lever * tb, b)
            bend = sum(c * w for c, w in zip(controls, ((1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t ** 2 * (1 - t),
                                                         t ** 3)))
            come = _samples(branch.centreline, branch.centreline.length, tangent)
            up = _samples(parent, foot + tangent, parent.length)
            points = np.vstack([come, bend[1:-1], up])
            arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
            bend_start, bend_end = arc[len(come) - 1], arc[-len(up)]
            # past the bend insertion counts along the parent from the foot of catheter_base's origin
            origin = float(parent.project(np.zeros((1, 3)))[0][0])
            zero = bend_end - (foot + tangent - origin)
            self.vessel_name = branch.name
            self.stage_inside = branch.ostium + branch.radius    # m the stage keeps inside the access vessel
            self.tangent, self.bend_length = tangent, bend_end - bend_start
            # the highest insertion keeps the stage stage_inside from the meeting point, on the branch
            self._highest_stage = bend_start + tangent - self.stage_inside - zero
            stage_limit = bend_start   # the stage stops where the bend starts
        self.path = Centreline(points, np.ones(len(points)))
        self.zero = zero
        self.stage_limit = stage_limit - zero
        if self.from_above:
            self._highest_stage = self.stage_limit
        self._frames = self._transported_frames()

    # -- along the path ----------------------------------------------------

    def point(self, s):
        """The path's point(s) (m) at ``s`` m along it past insertion 0 (where the base is at insertion ``s``)."""
        return self.path.at(np.asarray(s, float) + self.zero)

    def tangent_at(self, s):
        return self.path.tangent_at(np.asarray(s, float) + self.zero)

    def frame_at(self, s):
        """The path's frame (3x3, z its tangent) at ``s``: carried along without twist, catheter_base's
        own turned least onto the tangent at insertion 0."""
        return self._frames[self._segment(float(s) + self.zero)]

    def _segment(self, arc):
        return int(np.clip(np.searchsorted(self.path.arc, arc, side='right') - 1, 0, len(self._frames) - 1))

    def _transported_frames(self):
        axes = self.path.axes
        normals = [np.cross([0.0, 1.0, 0.0], axes[0]) if abs(axes[0][1]) < 0.9 else np.cross(axes[0],
                                                                                             [1.0, 0.0, 0.0])]
        normals[0] /= np.linalg.norm(normals[0])
        for k in range(1, len(axes)):
            normals.append(_least_rotation(axes[k - 1], axes[k]) @ normals[-1])
        normals = np.array(normals)
        normals -= np.einsum('kj,kj->k', normals, axes)[:, None] * axes
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        # twist every frame alike so that the one at insertion 0 is catheter_base's turned least onto it
        k = int(np.clip(np.searchsorted(self.path.arc, self.zero, side='right') - 1, 0, len(axes) - 1))
        wanted = _least_rotation(np.array([0.0, 0.0, 1.0]), axes[k])[:, 0]
        twist = math.atan2(float(np.dot(np.cross(normals[k], wanted), axes[k])), float(np.dot(normals[k], wanted)))
        turned = np.array([rotation_about(axis, twist) @ n for axis, n in zip(axes, normals)])
        return np.stack([turned, np.cross(axes, turned), axes], axis=2)

    # -- the stage ---------------------------------------------------------

    def stage_arc(self, insertion):
        """``s`` of the stage at ``insertion``: ``shaft_length`` behind the base, stopped at ``stage_limit``."""
        return min(float(insertion) - self.shaft_length, self.stage_limit)

    def stage_pose(self, insertion):
        """(position m, rotation 3x3) of the stage at ``insertion``: on the path, its z along it."""
        s = self.stage_arc(insertion)
        return self.point(s), self.frame_at(s)

    def stage_position(self, insertion):
        """Where the stage holds the shaft's end (m) at ``insertion``."""
        return self.stage_pose(insertion)[0]

    def highest_insertion(self):
        """The highest insertion (m) at which the stage still pushes from inside the access vessel: from the
        groin ``stage_inside`` from the meeting point of the centrelines (the branch's radius beyond its
        ostium); from above ``stage_inside`` short of the vessel's distal end."""
        return self._highest_stage + self.shaft_length

    def hinge_angles(self, insertion, joint_arcs):
        """(joints, 2): each joint's hinge angles (rad, about its x then its y) that lay the chain along the path.

        ``joint_arcs``: m along the chain from the stage of every joint, then of the tip. Each link
        after a joint lies along the path's chord to the next; the first link, fixed to the stage,
        along the stage's z.
        """
        start = self.stage_arc(insertion)
        chords = np.diff(self.point(start + np.asarray(joint_arcs, float)), axis=0)
        chords /= np.linalg.norm(chords, axis=1)[:, None]
        frame = self.frame_at(start)
        angles = np.zeros((len(chords), 2))
        for j, chord in enumerate(chords):
            z = frame.T @ chord
            about_y = math.asin(float(np.clip(z[0], -1.0, 1.0)))
            about_x = math.atan2(-float(z[1]), float(z[2]))
            angles[j] = about_x, about_y
            frame = frame @ rotation_about(np.array([1.0, 0.0, 0.0]), about_x) @ rotation_about(
                np.array([0.0, 1.0, 0.0]), about_y)
        return angles

"""The way into the scene: the stage pushing the shaft up an access vessel, bending into its parent; no rclpy.

The access path is the centreline the catheter follows from the stage: the
access vessel's axis (an iliac artery), a circular bend of ``BEND_RADIUS``
tangent to it and to the parent vessel's axis (the aorta), then the parent's
axis. Insertion keeps its meaning of every backend: the bending section's
base is ``insertion`` metres up the parent's axis from where the two axes
meet (the bifurcation), or down the access vessel for a negative one; the
stage, ``shaft_length`` of catheter behind it, moves on the access vessel's
axis. The path gives the stage's pose and a shape to start from (the
chain laid along it); the walls decide the shape from then on.

Without an access vessel the stage moves along ``catheter_base`` +z and the
catheter starts straight on it, as before.
"""

import math

import numpy as np

from catheter_kinematics.model import rotation_about

BEND_RADIUS = 0.03   # m: the path's bend between the axes (stays within 2 mm of the vessels' axes at 40 deg)


class AccessPath:
    """Up the access branch of ``scene`` (its ``access``) and into the parent vessel."""

    def __init__(self, scene, shaft_length):
        branch = next(b for b in scene.branches if b.name == scene.access)
        parent = next(v for v in scene.vessels if v.name == branch.parent)
        self.origin = np.asarray(branch.origin, float)
        self.up = parent.axis                      # the direction of advance after the bend
        self.down = np.asarray(branch.direction, float)   # down the access vessel, away from the parent
        inward = -self.down
        self.turn = math.acos(float(np.clip(np.dot(inward, self.up), -1.0, 1.0)))  # rad, the bend
        normal = np.cross(inward, self.up)
        self.normal = normal / np.linalg.norm(normal)  # the bend's axis: inward turns about it to up
        self.tangent = BEND_RADIUS * math.tan(self.turn / 2.0)  # m from the meeting point to the bend
        self.bend_length = BEND_RADIUS * self.turn
        self.shaft_length = shaft_length
        # the stage's frame: catheter_base turned back by the bend, so that its z is up the access
        # vessel and the catheter, bent by the path, arrives in the parent with catheter_base's frame
        self.stage_rotation = rotation_about(self.normal, -self.turn)
        self.branch = branch
        self.stage_inside = branch.ostium + branch.radius   # m the stage keeps inside the access vessel

    def point(self, s):
        """The path's point (m) at ``s`` m from the start of the bend (negative: on the access axis)."""
        if s <= 0.0:
            return self.origin + (self.tangent - s) * self.down
        if s >= self.bend_length:
            return self.origin + (self.tangent + s - self.bend_length) * self.up
        start = self.origin + self.tangent * self.down
        centre = start + BEND_RADIUS * np.cross(self.normal, -self.down)
        return centre + rotation_about(self.normal, s / BEND_RADIUS) @ (start - centre)

    def base_arc(self, insertion):
        """s of the bending section's base at ``insertion``: ``insertion`` up the parent's axis."""
        return insertion - self.tangent + self.bend_length

    def stage_position(self, insertion):
        """Where the stage holds the shaft's end (m) at ``insertion``: on the access vessel's axis."""
        return self.point(min(0.0, self.base_arc(insertion) - self.shaft_length))

    def highest_insertion(self):
        """The highest insertion (m) at which the stage still pushes from inside the access vessel.

        Inside: ``stage_inside`` from the meeting point of the axes (the vessel's radius beyond its
        ostium), on its axis.
        """
        return 2.0 * self.tangent - self.bend_length + self.shaft_length - self.stage_inside

    def hinge_angles(self, insertion, joint_arcs):
        """Each joint's turn (rad, about ``normal``) that lays the chain along the path.

        ``joint_arcs``: m along the chain from the stage of every joint, then of the tip. Each link
        after a joint lies along the path's chord to the next; the first link, fixed to the stage,
        points up the access vessel.
        """
        start = self.base_arc(insertion) - self.shaft_length
        points = np.array([self.point(start + a) for a in joint_arcs])
        chords = np.diff(points, axis=0)
        chords /= np.linalg.norm(chords, axis=1)[:, None]
        previous = np.vstack([-self.down, chords[:-1]])
        sines = np.cross(previous, chords) @ self.normal
        cosines = np.einsum('ij,ij->i', previous, chords)
        return np.arctan2(sines, cosines)

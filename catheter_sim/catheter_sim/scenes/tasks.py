"""Task evaluation: which rings the tip passed and which branches it entered.

Works on the tip of the backbone (position and heading in ``catheter_base``,
as the model's forward kinematics gives them). No rclpy here.
"""

import math

import numpy as np


def heading_error(heading, direction):
    """Angle (rad) between the tip heading and a unit axis."""
    cosine = float(np.dot(heading, direction) / np.linalg.norm(heading))
    return math.acos(max(-1.0, min(1.0, cosine)))


def branch_entered(branch, tip, heading, tolerance):
    """True when the tip is in the branch's lumen, past its ostium, heading along it.

    ``tip`` (m) and ``heading`` (the tip frame's z axis) are in catheter_base.
    """
    offset = np.asarray(tip, dtype=float) - branch.origin
    s = float(np.dot(offset, branch.direction))
    if not branch.ostium <= s <= branch.ostium + branch.length:
        return False
    radial = np.linalg.norm(offset - s * branch.direction)
    return radial <= branch.radius and heading_error(heading, branch.direction) <= tolerance


def ring_crossed(ring, previous_tip, tip):
    """True when the tip went through the ring's opening between two samples.

    The segment from ``previous_tip`` to ``tip`` must cross the ring's plane
    along its normal (from behind to in front) inside ``inner_radius``.
    """
    before = float(np.dot(np.asarray(previous_tip) - ring.center, ring.normal))
    after = float(np.dot(np.asarray(tip) - ring.center, ring.normal))
    if not (before < 0.0 <= after):
        return False
    fraction = before / (before - after)
    crossing = np.asarray(previous_tip) + fraction * (np.asarray(tip) - np.asarray(previous_tip))
    return np.linalg.norm(crossing - ring.center - np.dot(crossing - ring.center, ring.normal) * ring.normal) <= ring.inner_radius


def entered_branches(scene, tip, heading):
    """Names of every branch (target or not) the tip is in now."""
    return [b.name for b in scene.branches if branch_entered(b, tip, heading, scene.heading_tolerance)]


class TaskTracker:
    """Follows a session and remembers when each target was first reached.

    Rings must be passed in order (the course); branches may be entered in
    any order.
    """

    def __init__(self, scene):
        self.scene = scene
        self.reached = {}          # target name -> time (s) first reached
        self._previous_tip = None
        self._next_ring = 0

    @property
    def targets(self):
        return self.scene.targets

    @property
    def done(self):
        return len(self.reached) == len(self.targets)

    def update(self, time, tip, heading):
        """Take one tip sample at ``time`` (s); return the targets reached by it."""
        tip = np.asarray(tip, dtype=float)
        new = []
        rings = self.scene.rings
        if self._previous_tip is not None and self._next_ring < len(rings):
            ring = rings[self._next_ring]
            if ring_crossed(ring, self._previous_tip, tip):
                new.append(ring.name)
                self._next_ring += 1
        self._previous_tip = tip
        for name in entered_branches(self.scene, tip, heading):
            if name in self.targets and name not in self.reached and name not in new:
                new.append(name)
        for name in new:
            self.reached[name] = time
        return new

    def summary_rows(self):
        """(target, reached?, time or None) for every target, in scene order."""
        return [(name, name in self.reached, self.reached.get(name)) for name in self.targets]

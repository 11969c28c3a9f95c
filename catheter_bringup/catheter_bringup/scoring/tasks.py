"""Task evaluation: which rings the tip passed and which branches it entered.

Works on the tip of the backbone (position and heading in ``catheter_base``),
as the model's forward kinematics gives it or, with the physics backend, as
the physical catheter's centreline ends. A physical shape is scored with the
lumen rule too: a target counts only while the catheter is in the lumen, not
pushed through a wall to get there (see :meth:`TaskTracker.update`). Each
target also keeps the largest wall force and deepest penetration seen on the
way to it. A target behind a stent graft counts only entered through its
fenestration: the backbone (the physical one, or the model's) must cross the
graft's wall within it, and one the graft covers never counts. No rclpy here.
"""

import numpy as np

from catheter_navigation.lumen import branch_entered, wall_depths
from catheter_navigation.planning import covering_graft, through_its_fenestration

# m: how far the physical catheter may be in a wall while a target still counts
# (a backbone point outside the lumen, or a contact's penetration). A pushing
# contact overlaps a little in MuJoCo (its constraints are soft); more than half
# the 6 Fr catheter's 2 mm is no longer a touch but a way through the wall.
WALL_TOLERANCE = 0.001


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
    offset = crossing - ring.center
    return np.linalg.norm(offset - np.dot(offset, ring.normal) * ring.normal) <= ring.inner_radius


def entered_branches(scene, tip, heading):
    """Names of every branch (target or not) the tip is in now."""
    return [b.name for b in scene.branches if branch_entered(b, tip, heading, scene.heading_tolerance)]


def backbone_wall_depth(scene, backbone):
    """How far (m) the deepest point of ``backbone`` ((N, 3) m, catheter_base) is outside every lumen."""
    points = np.asarray(backbone, dtype=float).reshape(-1, 3)
    return float(np.max(wall_depths(scene, points))) if len(points) else 0.0


class TaskTracker:
    """Follows a session and remembers when each target was first reached.

    Rings must be passed in order (the course); branches may be entered in
    any order. Contacts (:meth:`record_contact`, physical shapes only) are
    kept per leg: from the start, or the last target reached, to the next
    one; a target reached freezes the leg's maxima as its own.
    """

    def __init__(self, scene):
        self.scene = scene
        self._branches = {b.name: b for b in scene.branches}
        self.reached = {}          # target name -> time (s) first reached
        self.inside = []           # branches (target or not) the tip is in after the last update
        self.wall_force = {}       # target name -> largest contact force on the way to it, N
        self.penetration = {}      # target name -> deepest contact penetration on the way to it, m
        self._leg_force = 0.0      # N, the current leg's largest contact force
        self._leg_penetration = 0.0  # m, its deepest penetration
        self._previous_tip = None
        self._next_ring = 0

    @property
    def targets(self):
        return self.scene.targets

    @property
    def done(self):
        return len(self.reached) == len(self.targets)

    def record_contact(self, force, penetration):
        """Take one contact sample: the largest contact force (N) and deepest penetration (m) now.

        Every sample counts (the physics publishes faster than the scene is
        evaluated, and a peak between two evaluations is still a peak).
        """
        self._leg_force = max(self._leg_force, float(force))
        self._leg_penetration = max(self._leg_penetration, float(penetration))

    def update(self, time, tip, heading, backbone=None, penetration=None, model_backbone=None):
        """Take one tip sample at ``time`` (s); return the targets reached by it.

        Without ``backbone`` (the kinematic model, hardware) the tip alone
        decides. With it (the physical centreline, (N, 3) m, base to tip) the
        lumen rule applies: a branch counts only while no backbone point is
        more than WALL_TOLERANCE outside the lumen (a catheter pushed through
        the aortic wall can put its tip in a branch) and the latest contact
        ``penetration`` (m; None: no contact known) is within WALL_TOLERANCE;
        a ring (no lumen) only needs the penetration rule.

        A branch behind a graft counts only while the backbone (``backbone``,
        or else ``model_backbone``: the model's, (N, 3) m, base to tip) crosses
        the graft's wall within the branch's fenestration; one the graft
        covers, never (without either backbone its fenestration is enough).
        """
        tip = np.asarray(tip, dtype=float)
        physical = backbone is not None
        clear = penetration is None or penetration <= WALL_TOLERANCE
        new = []
        rings = self.scene.rings
        if self._previous_tip is not None and self._next_ring < len(rings):
            ring = rings[self._next_ring]
            if ring_crossed(ring, self._previous_tip, tip) and clear:
                new.append(ring.name)
                self._next_ring += 1
        self._previous_tip = tip
        self.inside = entered_branches(self.scene, tip, heading)
        if physical and self.inside and not (clear and backbone_wall_depth(self.scene, backbone) <= WALL_TOLERANCE):
            self.inside = []
        path = backbone if physical else model_backbone
        self.inside = [name for name in self.inside if self._through_grafts(name, path)]
        for name in self.inside:
            if name in self.targets and name not in self.reached and name not in new:
                new.append(name)
        for name in new:
            self.reached[name] = time
            self.wall_force[name] = self._leg_force
            self.penetration[name] = self._leg_penetration
        if new:
            self._leg_force = self._leg_penetration = 0.0
        return new

    def _through_grafts(self, name, path):
        """The graft rule for branch ``name`` (update): True when no graft is in the way."""
        branch = self._branches[name]
        if not self.scene.grafts:
            return True
        if path is None:
            graft, hole = covering_graft(self.scene, branch)
            return graft is None or hole is not None
        return through_its_fenestration(self.scene, branch, path)

    def wall_maxima(self, name):
        """(largest contact force N, deepest penetration m) on the way to target ``name``.

        Frozen once it is reached; while it is not, the current leg's so far.
        """
        if name in self.reached:
            return self.wall_force[name], self.penetration[name]
        return self._leg_force, self._leg_penetration

    def summary_rows(self):
        """(target, reached?, time or None) for every target, in scene order."""
        return [(name, name in self.reached, self.reached.get(name)) for name in self.targets]

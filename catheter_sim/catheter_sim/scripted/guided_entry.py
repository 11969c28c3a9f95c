"""The scripted operator on the physical catheter: closed loop on the measured tip pose.

On the physics backend the catheter touches the vessel walls and cannot pass
through them, so the kinematic model's inverse kinematics (``planning``) no
longer says where the tip ends up. This operator watches the tip pose (as an
electromagnetic tracker, or a clinician on fluoroscopy, would) and uses the
wall as clinicians do. No rclpy here.

A branch, per attempt:

1. ``RETREAT``: leave the branch the last attempt went into by the way the
   tip came in, reversed (last done, first undone): pull back to where the
   turn began (bends held), relax the proximal bend to the lean (stage
   held), pull back to where the slide began with the lean and the distal
   bend held (the tip slides down the wall it came up by, nose trailing)
   and only there, in the parent's lumen, straighten and move the stage to
   the start: the distal segment's base the attempt's height (``attempts``)
   under the ostium centre. On the way the proximal segment leans the tip
   onto the parent's axis: a catheter up an iliac rests on the far wall,
   and its tip, moved up that wall, drops into the branches there. The aim
   then leans afresh. (Pulling back with both
   bends held flips the tip at the ostium's rim and jams it there: 10-17 N
   in MuJoCo; the way in reversed stays under 0.4 N.) A slide whose tip
   never dropped in straightens where it is. Without a way in (the first
   target): pull back with the bends held until the tip is in a vessel's
   lumen, then straighten; past ``phase_timeout``, straighten where the tip
   is.
2. ``AIM``: bend the distal segment towards the branch's azimuth, and lean
   the proximal one until the tip lies on the parent's wall at that azimuth
   (closed loop on the tip's position across the lumen). A catheter that
   comes up an iliac artery enters the aorta tilted, its base off the axis:
   without the lean the distal bend alone leaves the tip in the middle of
   the lumen, short of the wall it must slide on.
3. ``SLIDE``: advance; the pre-bent tip slides up the wall and drops into
   the ostium. The lean follows the base's tilt (which straightens as the
   base rises) until the tip is ``lean_hold_below`` under the ostium, then
   holds, so that it does not pull the tip back out as it drops. Done when
   the tip is in the branch's lumen ``entry_margin`` past the ostium.
4. ``TURN``: add the proximal bend (stage held) on top of the lean, so that
   the sum of the bends, less the base's tilt, is about the branch's
   take-off angle: with length-controlled tendons the tip's heading relative
   to the base is the sum of the bends, whatever the walls do to the shape.
5. ``ADVANCE``: advance until the evaluator has counted the branch or the
   tip is ``depth`` past the ostium, while the tip follows the stage (when
   it stops following, the shaft buckles in the aorta: advancing stops
   there). No further once counted: two constant-curvature segments cannot
   take the ostium's corner, so pushing deeper presses the body on the
   ostium's caudal rim (5-17 N of chattering contact in MuJoCo at 5-20 mm).
6. ``DWELL``: hold until the evaluator has counted the branch.

Each phase is bounded (stage travel or time). A failed attempt retreats and
retries with another start height and split of the turn; after the last
one the target is given up (``gave_up`` says why) and the next one taken.

A ring: back out of the previous ring with the bends held (the body would
drag through it if it straightened there), straighten, stage the tip
``ring_approach`` behind the ring's plane, make the bend of the kinematic
plan's waypoint there, then advance through the ring while steering the bend
so that the tip's predicted crossing point is the ring's centre.
"""

import enum
import math
from dataclasses import dataclass

import numpy as np

from catheter_navigation.lumen import wall_depth
from catheter_navigation.lumen import branch_coordinates, heading_error
from catheter_navigation.steering import rates_towards


class GuidedPhase(enum.Enum):
    RETREAT = 'retreat'      # the way in reversed to the parent's lumen, then straight and to the start
    AIM = 'aim'              # distal bend towards the branch (stage held)
    SLIDE = 'slide'          # advance until the tip drops into the ostium
    TURN = 'turn'            # add the proximal bend (stage held)
    ADVANCE = 'advance'      # into the branch, steering the turn on the tip heading
    BACK_OUT = 'back_out'    # ring: pull back bent behind the last ring's plane
    STAGE = 'stage'          # ring: straight, tip behind the ring's plane
    BEND = 'bend'            # ring: make the waypoint's bend (stage held)
    THREAD = 'thread'        # ring: advance through, steering the crossing point
    DWELL = 'dwell'          # hold until the evaluator has the target
    DONE = 'done'


@dataclass(frozen=True)
class GuidedSettings:
    gain: float = 2.0                  # 1/s: rate = gain * error
    max_bend_rate: float = 0.5         # rad/s per bending-vector component
    max_insertion_rate: float = 0.01   # m/s
    bend_tolerance: float = 0.01       # rad
    insertion_tolerance: float = 0.0005  # m
    dwell_time: float = 0.5            # s held at a reached target
    # Branches. One attempt per entry: (distal base below the ostium centre m,
    # sum of the bends minus the take-off angle rad).
    attempts: tuple = ((0.070, math.radians(5.0)), (0.060, math.radians(12.0)), (0.085, math.radians(-5.0)))
    entry_margin: float = 0.006        # m past the ostium: the tip is in the branch (the turn starts)
    escape_depth: float = 0.002        # m: a tip this far outside every lumen went into a wall
    # The lean: the proximal bend that puts the tip on the parent's wall at the branch's azimuth.
    wall_offset: float = 0.0015        # m from the parent's wall to the tip's centreline (its radius and 0.5 mm)
    lean_gain: float = 20.0            # rad/s of proximal bend per m of the tip's distance from there
    lean_tolerance: float = 0.003      # m: the tip is on the wall (the aim is done)
    lean_hold_below: float = 0.012     # m under the ostium centre, along the parent, where the lean holds
    slide_travel: float = 0.06         # m of advance from the start before the slide fails
    depth: float = 0.025               # m past the ostium to advance to
    advance_travel: float = 0.04       # m of advance after the turn, at most
    buckle_slack: float = 0.004        # m the stage may advance more than the tip before advancing stops
    pull_back_travel: float = 0.08     # m of pulling back bent, at most
    slide_back_rate: float = 0.005     # m/s: down the wall the tip came up by (at 10 mm/s its nose catches
                                       # the ostium's rim: 1.1 N in MuJoCo, against 0.4 N at 5 mm/s)
    exit_margin: float = 0.0005        # m inside the parent's lumen: the tip is back in it
    branch_clearance: float = 0.004    # m around a branch's lumen where the tip is still in it
    # Rings.
    ring_approach: float = 0.03        # m: the tip staged this far behind the ring's plane
    ring_overshoot: float = 0.02       # m past the plane before a threading fails
    ring_clearance: float = 0.01       # m behind a ring's plane to back out to
    crossing_gain: float = 1.5         # 1/s: bend correction per m of predicted crossing error
    ring_attempts: int = 2
    # Every phase.
    phase_timeout: float = 20.0        # s
    dwell_timeout: float = 3.0         # s at a target without the evaluator counting it


class _EntryPath:
    """How the tip went into a branch: the slide's bends, the stage where the slide and the turn began."""

    def __init__(self, branch, slide_bend, slide_from):
        self.branch, self.slide_bend, self.slide_from = branch, slide_bend, slide_from
        self.turn_from = None     # m: the stage when the tip dropped into the ostium (None: it did not)


def _finite_pose(tip_pose):
    pose = np.asarray(tip_pose, dtype=float)
    return pose.shape == (4, 4) and bool(np.all(np.isfinite(pose)))


class GuidedOperator:
    """Bend and insertion rates from the measured configuration and the physical tip pose.

    ``waypoints``: the kinematic plan (``plan_session``); its rings' bends
    are the starting point of each threading, its order the order of the
    targets. ``log``: a callable taking one line (why an attempt failed).
    """

    def __init__(self, model, scene, waypoints, settings=GuidedSettings(), log=None):
        self.model = model
        self.scene = scene
        self.settings = settings
        self.log = log or (lambda line: None)
        self.waypoints = list(waypoints)
        self.rings = {r.name: r for r in scene.rings}
        self.branches = {b.name: b for b in scene.branches}
        self.vessels = {v.name: v for v in scene.vessels}
        self.index = 0
        self.attempt = 0
        self.gave_up = {}             # target -> why
        self.phase = GuidedPhase.DONE
        self._phase_started = 0.0
        self._mark = 0.0              # m: the stage where the current phase started
        self._goal = None             # (q, insertion) the current phase moves to
        self._last_ring = None        # the last ring reached
        self._insertion = 0.0         # m: the stage at the last step
        self._depth_mark = 0.0        # m: the tip's depth along the branch when the advance began
        self._correction = None       # ring: the bend correction of the crossing loop
        self._entry = None            # branch: the way the tip went in on the last attempt (_EntryPath)
        self._leave_step = 0          # branch: how far back along it (_leave)
        self._lean = np.zeros(model.n_dof)  # rad: the proximal bend that puts the tip on the wall
        self._dt = 0.0
        self._time = 0.0
        if self.waypoints:
            self._begin_target(0.0)

    # -- bookkeeping -----------------------------------------------------

    @property
    def current(self):
        return self.waypoints[self.index] if self.index < len(self.waypoints) else None

    def _set(self, phase, time, insertion=None):
        """Enter ``phase``; its stage travel counts from ``insertion`` (default: the stage now)."""
        self.phase, self._phase_started = phase, time
        self._pulled_back = False
        if phase in (GuidedPhase.RETREAT, GuidedPhase.AIM):
            # each leans afresh: the last slide's lean is in its _EntryPath, the aim starts from none
            self._lean = np.zeros_like(self._lean)
        self._leave_step = 0
        self._mark = self._insertion if insertion is None else insertion

    def _begin_target(self, time):
        self.attempt = 0
        w = self.current
        if w is None:
            self._set(GuidedPhase.DONE, time)
        elif w.target in self.rings:
            self._set(GuidedPhase.BACK_OUT, time)
        else:
            self._set(GuidedPhase.RETREAT, time)

    def _next_target(self, time):
        self.index += 1
        self._begin_target(time)

    def _fail(self, time, why):
        """This attempt failed: log it, then retry or give the target up."""
        w = self.current
        self.attempt += 1
        tries = self.settings.ring_attempts if w.target in self.rings else len(self.settings.attempts)
        self.log(f'{w.target}: attempt {self.attempt} failed: {why}')
        if self.attempt >= tries:
            self.gave_up[w.target] = why
            self.log(f'{w.target}: given up after {tries} attempts')
            self._next_target(time)
        else:
            self._set(GuidedPhase.BACK_OUT if w.target in self.rings else GuidedPhase.RETREAT, time)

    # -- motion ----------------------------------------------------------

    def _towards(self, q, insertion, q_goal, insertion_goal):
        """rates_towards, with the stage's goal kept within the scene's insertion limits."""
        insertion_goal = float(np.clip(insertion_goal, *self.scene.insertion_limits))
        return rates_towards(self.settings, q, insertion, q_goal, insertion_goal)

    def _bend_towards(self, thetas, azimuth):
        return self.model.bend_towards(np.minimum(np.asarray(thetas, dtype=float), self.model.max_bend), azimuth)

    # -- branches --------------------------------------------------------

    def _branch_plan(self, branch):
        """(distal base below the ostium, proximal bend, distal bend) of this attempt."""
        below, extra = self.settings.attempts[self.attempt]
        limits = self.model.max_bend
        distal = min(float(limits[-1]), branch.take_off_angle)
        proximal = float(np.clip(branch.take_off_angle + extra - distal, 0.0, limits[0]))
        return below, proximal, distal

    def _start_insertion(self, branch, below):
        """Stage position that puts the distal segment's base ``below`` m under the ostium centre."""
        ostium = branch.point(branch.ostium)
        parent = self.vessels[branch.parent]
        height = float(np.dot(ostium - parent.start, parent.axis))
        return height - below - float(np.sum(self.model.lengths[:-1]))

    def _in_branch(self, branch, tip):
        s, radial = branch_coordinates(branch, tip)
        return branch.ostium + self.settings.entry_margin <= s <= branch.ostium + branch.length \
            and radial <= branch.radius

    def _off_the_wall(self, branch, tip, on_the_wall=True):
        """(m) Where the tip should be across the parent's lumen, less where it is, and how far (m) the tip
        is below the ostium centre along the parent. Where: on its wall at the branch's azimuth, or
        (``on_the_wall`` False) on its axis."""
        parent = self.vessels[branch.parent]
        outward = branch.direction - np.dot(branch.direction, parent.axis) * parent.axis
        outward = outward / np.linalg.norm(outward)
        relative = tip - parent.start
        along = float(np.dot(relative, parent.axis))
        goal = (parent.radius - self.settings.wall_offset) * outward if on_the_wall else np.zeros(3)
        below = float(np.dot(branch.point(branch.ostium) - parent.start, parent.axis)) - along
        return goal - (relative - along * parent.axis), below

    def _leaning_fully(self):
        """The lean is at the proximal segment's bend limit: it can do no more."""
        return float(np.linalg.norm(self._lean[:2])) >= float(self.model.max_bend[0]) - self.settings.bend_tolerance

    def _steer_lean(self, branch, tip, on_the_wall=True):
        """Lean the proximal segment towards where the tip should be (_off_the_wall); (m) how far off it is."""
        error, _ = self._off_the_wall(branch, tip, on_the_wall)
        size = float(np.linalg.norm(error))
        if size > 0.0:
            turn = min(self.settings.lean_gain * size, self.settings.max_bend_rate) * self._dt
            thetas = np.zeros(self.model.n_segments)
            thetas[0] = turn
            self._lean = self._lean + self.model.bend_towards(thetas, math.atan2(error[1], error[0]))
            self._lean = self.model.within_bend_limits(self._lean)
        return size

    def _leaned(self, q):
        """Bends ``q`` with the lean added to the proximal segment's (within the bend limits)."""
        return self.model.within_bend_limits(np.asarray(q, dtype=float) + self._lean)

    def _step_branch(self, time, q, insertion, reached, tip, heading, branch):
        s, P = self.settings, GuidedPhase
        zero = np.zeros_like(q)
        azimuth = math.atan2(branch.direction[1], branch.direction[0])
        below, proximal, distal = self._branch_plan(branch)
        elapsed = time - self._phase_started
        if self.phase is P.RETREAT:
            if self._entry is not None and not self._pulled_back:
                bend, stage = self._leave(time, q, insertion)
                if bend is not None:
                    return bend, stage
                self._pulled_back = self._entry is None   # back where the slide began: straighten
            bent = np.max(np.abs(q)) > s.bend_tolerance
            if bent and not self._pulled_back and not self._in_a_vessel(tip):
                # bends held: back until the tip is in the parent vessel again
                if insertion <= self.scene.insertion_limits[0] + s.insertion_tolerance \
                        or self._mark - insertion > s.pull_back_travel or elapsed > s.phase_timeout:
                    self.log(f'{branch.name}: could not pull the tip back into a vessel; straightening')
                    self._pulled_back = True
                else:
                    return zero, -s.max_insertion_rate
            self._pulled_back = True
            # straight but for the lean that keeps the tip on the parent's axis: a catheter that comes
            # up an iliac leans on the far wall, and its tip, moved up that wall, drops into a branch
            self._steer_lean(branch, tip, on_the_wall=False)
            bend, stage, arrived = self._towards(q, insertion, self._lean, self._start_insertion(branch, below))
            if arrived:
                self._set(P.AIM, time, insertion)
            return bend, stage
        slide_bend = self._leaned(self._bend_towards([0.0, distal], azimuth))
        if self.phase is P.AIM:
            off = self._steer_lean(branch, tip)
            bend, stage, arrived = self._towards(q, insertion, slide_bend, self._mark)
            if (arrived and (off < s.lean_tolerance or self._leaning_fully())) or elapsed > s.phase_timeout:
                self._entry = _EntryPath(branch, slide_bend, insertion)
                self._set(P.SLIDE, time, insertion)
            return bend, stage
        if self.phase is P.SLIDE:
            if self._in_branch(branch, tip):
                self._entry.turn_from = insertion
                self._set(P.TURN, time, insertion)
                return zero, 0.0
            if insertion - self._mark > s.slide_travel or elapsed > s.phase_timeout \
                    or insertion >= self.scene.insertion_limits[1] - s.insertion_tolerance:
                depth, _ = branch_coordinates(branch, tip)
                self._fail(time, f'the tip did not drop into the ostium in {(insertion - self._mark) * 1e3:.0f} mm '
                                 f'of advance (tip {(depth - branch.ostium) * 1e3:.0f} mm along the branch '
                                 f'from the ostium)')
                return zero, 0.0
            if self._off_the_wall(branch, tip)[1] > s.lean_hold_below:
                self._steer_lean(branch, tip)
            self._entry.slide_bend = slide_bend
            bend, _, _ = self._towards(q, insertion, slide_bend, insertion)
            return bend, s.max_insertion_rate
        if self.phase is P.TURN:
            if not self._in_branch(branch, tip) and branch_coordinates(branch, tip)[0] < branch.ostium:
                self._fail(time, 'the tip fell out of the ostium while the proximal segment bent')
                return zero, 0.0
            bend, stage, arrived = self._towards(q, insertion,
                                                 self._leaned(self._bend_towards([proximal, distal], azimuth)),
                                                 self._mark)
            if arrived or elapsed > s.phase_timeout:
                self._depth_mark = branch_coordinates(branch, tip)[0]
                self._set(P.ADVANCE, time, insertion)
            return bend, stage
        if self.phase in (P.ADVANCE, P.DWELL):
            depth, radial = branch_coordinates(branch, tip)
            if depth < branch.ostium or radial > 2.0 * branch.radius:
                self._fail(time, f'the tip left the branch ({(depth - branch.ostium) * 1e3:.0f} mm past the '
                                 f'ostium, {radial * 1e3:.1f} mm off its axis)')
                return zero, 0.0
            bend, _, _ = self._towards(q, insertion, self._leaned(self._bend_towards([proximal, distal], azimuth)),
                                       insertion)
            if self.phase is P.ADVANCE:
                # counted: pushing deeper only presses the body on the ostium's rim
                deep = depth >= branch.ostium + s.depth or branch.name in reached
                # the tip no longer follows the stage: the shaft buckles in the aorta
                stuck = (insertion - self._mark) - (depth - self._depth_mark) > s.buckle_slack
                if deep or stuck or insertion - self._mark > s.advance_travel or elapsed > s.phase_timeout \
                        or insertion >= self.scene.insertion_limits[1] - s.insertion_tolerance:
                    self._set(P.DWELL, time, insertion)
                    return bend, 0.0
                return bend, s.max_insertion_rate
            if branch.name in reached:
                if elapsed >= s.dwell_time:
                    self._next_target(time)
                return bend, 0.0
            if elapsed > s.dwell_timeout:
                self._fail(time, f'in the branch {(depth - branch.ostium) * 1e3:.0f} mm past the ostium, '
                                 f'heading {math.degrees(heading_error(heading, branch.direction)):.1f} deg '
                                 f'off its axis, but not counted')
                return zero, 0.0
            return bend, 0.0
        raise AssertionError(self.phase)

    def _leave(self, time, q, insertion):
        """Back out of the branch the last attempt went into along the way in, reversed.

        (bend rates, stage rate), or (None, None) when the tip is back where
        the slide began (the parent's lumen) and may straighten there.
        Undone last first: the advance (stage back, bends held), the turn
        (proximal bend back to the lean, stage held), the slide (stage back
        with the lean and the distal bend held: the tip slides down the wall
        it came up by; straightened at the ostium's rim, it swings back in).
        A slide that never dropped in has nothing to undo: the tip straightens
        where it is (pulled back with the lean held, the shaft wedges in the
        access vessel's bend: 15-20 N in MuJoCo).
        """
        s, e = self.settings, self._entry
        if time - self._phase_started > s.phase_timeout:
            self.log(f'{e.branch.name}: could not back out along the way in; straightening')
            self._entry = None
            return None, None
        if e.turn_from is None:   # the tip never dropped in: it is in the parent's lumen already
            self._entry = None
            return None, None
        if self._leave_step == 0:
            if insertion <= e.turn_from + s.insertion_tolerance:
                self._leave_step = 1
            else:
                return np.zeros_like(q), -s.max_insertion_rate
        if self._leave_step == 1:
            bend, _, _ = self._towards(q, insertion, e.slide_bend, insertion)
            if np.max(np.abs(e.slide_bend - q)) > s.bend_tolerance:
                return bend, 0.0
            self._leave_step = 2
        if insertion > e.slide_from + s.insertion_tolerance:
            bend, _, _ = self._towards(q, insertion, e.slide_bend, insertion)
            return bend, -s.slide_back_rate
        self._entry = None
        return None, None

    def _in_a_vessel(self, tip):
        """True when the tip is well inside a vessel's lumen and in no branch (safe to straighten)."""
        for branch in self.branches.values():
            s, radial = branch_coordinates(branch, tip)
            if s >= branch.ostium and radial <= branch.radius + self.settings.branch_clearance:
                return False
        for vessel in self.vessels.values():
            rel = tip - vessel.start
            along = float(np.dot(rel, vessel.axis))
            radial = np.linalg.norm(rel - along * vessel.axis)
            if radial <= vessel.radius - self.settings.exit_margin:
                return True
        return False

    # -- rings -----------------------------------------------------------

    def _behind(self, ring, tip):
        return float(np.dot(tip - ring.center, ring.normal))

    def _crossing_error(self, ring, tip, heading):
        """Where the tip, going on along its heading, would cross the ring's plane, from its centre (m)."""
        ahead = -self._behind(ring, tip)
        along = float(np.dot(heading, ring.normal))
        point = tip + heading * (ahead / along) if along > 0.3 and ahead > 0.0 else tip
        e = point - ring.center
        return e - np.dot(e, ring.normal) * ring.normal

    def _step_ring(self, time, q, insertion, reached, tip, heading, ring, waypoint):
        s, P = self.settings, GuidedPhase
        zero = np.zeros_like(q)
        elapsed = time - self._phase_started
        # the stage that puts the tip of the waypoint's bend ring_approach behind the plane
        tip_at_zero = self.model.tip_pose(waypoint.configuration, 0.0)[:3, 3]
        along = max(float(ring.normal[2]), 0.3)   # the stage moves along catheter_base z
        stage_at = (-float(np.dot(tip_at_zero - ring.center, ring.normal)) - s.ring_approach) / along
        if self.phase is P.BACK_OUT:
            ahead = [r for r in (self._last_ring, ring)
                     if r is not None and self._behind(r, tip) > -s.ring_clearance]
            bent = np.max(np.abs(q)) > s.bend_tolerance
            if bent and ahead and not self._pulled_back and elapsed < s.phase_timeout \
                    and insertion > self.scene.insertion_limits[0] + s.insertion_tolerance:
                return zero, -s.max_insertion_rate
            self._pulled_back = True
            bend, stage, arrived = self._towards(q, insertion, zero, insertion)
            if arrived:
                self._set(P.STAGE, time, insertion)
            return bend, stage
        if self.phase is P.STAGE:
            bend, stage, arrived = self._towards(q, insertion, zero, stage_at)
            if arrived:
                self._correction = np.zeros_like(q)
                self._set(P.BEND, time, insertion)
            return bend, stage
        q_goal = self.model.within_bend_limits(waypoint.configuration + self._correction)
        if self.phase is P.BEND:
            bend, stage, arrived = self._towards(q, insertion, q_goal, self._mark)
            if arrived or elapsed > s.phase_timeout:
                self._set(P.THREAD, time, insertion)
            return bend, stage
        if self.phase is P.THREAD:
            if ring.name in reached:
                self._set(P.DWELL, time, insertion)
                return zero, 0.0
            past = self._behind(ring, tip)
            if past > s.ring_overshoot or elapsed > s.phase_timeout \
                    or insertion >= self.scene.insertion_limits[1] - s.insertion_tolerance:
                miss = np.linalg.norm(self._crossing_error(ring, tip, heading))
                self._fail(time, f'the tip passed the plane {miss * 1e3:.0f} mm from the centre, not through it')
                return zero, 0.0
            if past < 0.0:
                error = self._crossing_error(ring, tip, heading)
                _, _, J = self.model.tip_position_and_jacobian(q)
                plane = np.eye(3) - np.outer(ring.normal, ring.normal)
                step = np.linalg.lstsq(plane @ J, -error, rcond=1e-3)[0]
                self._correction = self._correction + s.crossing_gain * step * self._dt
                q_goal = self.model.within_bend_limits(waypoint.configuration + self._correction)
            bend, _, _ = self._towards(q, insertion, q_goal, insertion)
            return bend, s.max_insertion_rate
        if self.phase is P.DWELL:
            if elapsed >= s.dwell_time:
                self._last_ring = ring
                self._next_target(time)
            return zero, 0.0
        raise AssertionError(self.phase)

    # -- the loop --------------------------------------------------------

    def step(self, time, q, insertion, reached, tip_pose):
        """Rates (bend rates rad/s, insertion rate m/s) for this sample.

        ``tip_pose``: the measured 4x4 tip pose in catheter_base (its z axis
        the heading). A pose that is not finite holds still (zero rates).
        """
        q = np.asarray(q, dtype=float)
        zero = (np.zeros_like(q), 0.0)
        self._dt = float(np.clip(time - self._time, 0.0, 0.1)) if self._time else 0.0
        self._time = time
        self._insertion = float(insertion)
        if self.phase is GuidedPhase.DONE or not _finite_pose(tip_pose) or not np.all(np.isfinite(q)) \
                or not math.isfinite(insertion):
            return zero
        pose = np.asarray(tip_pose, dtype=float)
        tip, heading = pose[:3, 3], pose[:3, 2]
        waypoint = self.current
        if waypoint.target in self.rings:
            bend, stage = self._step_ring(time, q, insertion, reached, tip, heading,
                                          self.rings[waypoint.target], waypoint)
        else:
            if self.phase in (GuidedPhase.SLIDE, GuidedPhase.TURN, GuidedPhase.ADVANCE) \
                    and wall_depth(self.scene, tip) > self.settings.escape_depth:
                self._fail(time, f'the tip is {wall_depth(self.scene, tip) * 1e3:.1f} mm into a wall '
                                 f'({self.phase.value})')
                return zero
            bend, stage = self._step_branch(time, q, insertion, reached, tip, heading,
                                            self.branches[waypoint.target])
        if self.phase is GuidedPhase.DONE:
            return zero
        return np.clip(bend, -self.settings.max_bend_rate, self.settings.max_bend_rate), \
            float(np.clip(stage, -self.settings.max_insertion_rate, self.settings.max_insertion_rate))

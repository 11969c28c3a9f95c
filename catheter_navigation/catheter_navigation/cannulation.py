"""Entering a branch of the vessel map with the tip, closed loop on the measured tip pose. No rclpy.

The navigator's logic: :class:`Cannulator` turns one goal (a target branch,
a depth) and the measured state (bending vectors, stage, ``tip_pose``) into
bend and insertion rates until the tip is in the branch, or the goal fails
with a reason (:class:`Outcome`). It uses the wall as clinicians do: the
walls, not the model, decide where a real catheter's tip goes, so every
phase ends on what the tip pose shows.

The geometry follows the parent's centreline, in the access's
``catheter_base`` (the stage at its origin): heights are arc lengths along
it from where the stage's origin lies, the way the catheter advances (up
from the groin, down from above; "under" the ostium below is short of it
that way), and the tip's place across the lumen is measured at its foot on
the centreline (:class:`OstiumGeometry`, :meth:`Cannulator._off_the_wall`).

Two ways in, chosen per target from the geometry and the stage's reach
(:meth:`Cannulator.plan`):

- **slide up** (``Strategy.SLIDE_UP``): the tip starts under the ostium,
  bent towards the branch, and is advanced up the wall until it drops in;
- **from above** (``Strategy.FROM_ABOVE``): for an ostium the tip cannot
  start under (low in the aorta, the stage's travel ends first) or a branch
  that leaves at a steep angle: the tip is advanced past the ostium, bent
  towards the wall, and pulled back down the wall until it drops in (what
  clinicians do with reverse-curve catheters).

An attempt, in phases (:class:`Phase`):

1. ``BACK_OUT``: back out of the branch the last goal went into by the way
   in, reversed (last done, first undone: the advance, the turn, the slide or
   the pull-back; while the turn is undone, a wall force over
   ``back_out_force`` backs the stage out first: straightening, the proximal
   segment swings the tip onto the branch's wall), then straighten in the
   parent's lumen and move the stage to the attempt's start. On the way the
   proximal segment leans the tip onto the parent's axis: a catheter up an
   iliac rests on the far wall, and its tip, moved along that wall, drops
   into the branches there. A slide whose tip never dropped in straightens
   where it is.
2. ``AIM``: bend the distal segment towards the branch's azimuth and lean
   the proximal one until the tip lies on the parent's wall there (closed
   loop on the tip's position across the lumen).
3. ``SLIDE`` (slide up: advance) or ``PULL_BACK`` (from above: pull back),
   the lean following the base's tilt, until the tip is in the branch's
   lumen ``entry_margin`` past the ostium. Near the ostium the lean holds, so
   that it does not pull the tip back out as it drops in.
4. ``TURN``: add the proximal bend (stage held) on top of the lean, so that
   the sum of the bends is about the branch's turn from the access.
5. ``ADVANCE``: advance until the tip is ``depth`` past the ostium (the
   goal's, or the map's entry rule: in the branch, heading along it within
   its ``heading_tolerance``), or until the tip stops following the stage
   (the shaft buckles: pushing on presses the body on the ostium's rim).
6. ``DWELL``: hold ``dwell_time`` with the tip in; the goal succeeds.

Each phase is bounded (stage travel or time). A failed attempt backs out and
retries with the next variation of the plan; after the last one the goal
fails ``GAVE_UP`` with the last reason.
"""

import enum
import math
from dataclasses import dataclass

import numpy as np

from catheter_navigation.approach import (Attempt, Strategy, attempt_turns, ostium_geometry, plan_approach,
                                          stage_height, start_insertion)
from catheter_navigation.lumen import branch_coordinates, branch_entered, heading_error, wall_depth
from catheter_navigation.planning import local_tangent
from catheter_navigation.steering import SteeringSettings, rates_towards


class Outcome(enum.IntEnum):
    """How a goal ended: the ``error_code`` constants of catheter_msgs/action/Cannulate."""
    NONE = 0
    UNKNOWN_TARGET = 1
    NO_TIP_POSE = 2
    OUT_OF_REACH = 3
    WALL_FORCE_EXCEEDED = 4
    GAVE_UP = 5
    TIMEOUT = 6
    OPERATOR_TOOK_OVER = 7
    CANCELED = 8


class Phase(enum.Enum):
    IDLE = 'idle'            # no goal
    # the way in reversed, then straight and to the attempt's start (the feedback calls it 'retreat')
    BACK_OUT = 'retreat'
    AIM = 'aim'              # distal bend towards the branch, the lean onto the wall (stage held)
    SLIDE = 'slide'          # slide up: advance until the tip drops into the ostium
    PULL_BACK = 'pull_back'  # from above: pull back until the tip drops into the ostium
    TURN = 'turn'            # add the proximal bend (stage held)
    ADVANCE = 'advance'      # into the branch
    DWELL = 'dwell'          # hold with the tip in; then the goal succeeds
    DONE = 'done'            # the goal ended (outcome says how)


@dataclass(frozen=True)
class CannulationSettings(SteeringSettings):
    """The steering (dwell_time: held with the tip in before the goal succeeds) and the ways in."""
    # true: the planner weighs its grid of ways in with the model and tries the best first
    # (approach.plan_approach); false: the reactive entry alone, ``attempts`` in their order (the ablation)
    planner: bool = True
    # false: no reach verdict but a covering graft's, every way in tried (make eval's control attempts)
    reach_check: bool = True
    # The reactive entry's ways in, in the order tried; those whose start the stage cannot reach are left out.
    attempts: tuple = (Attempt(Strategy.SLIDE_UP, 0.070, math.radians(5.0)),
                       Attempt(Strategy.SLIDE_UP, 0.060, math.radians(12.0)),
                       Attempt(Strategy.SLIDE_UP, 0.085, math.radians(-5.0)),
                       Attempt(Strategy.FROM_ABOVE, 0.015, math.radians(5.0)),
                       Attempt(Strategy.FROM_ABOVE, 0.025, math.radians(12.0)),
                       Attempt(Strategy.FROM_ABOVE, 0.010, math.radians(-5.0)))
    max_attempts: int = 3              # attempts per goal, at most (without the reach check: all)
    # rad a branch's turn may exceed the sum of the bend limits: the branch's walls turn the tip the rest
    # (on the physics, renals to 89 deg entered half the time, none of 90 deg or more)
    turn_margin: float = math.radians(16.0)
    entry_margin: float = 0.003        # m past the ostium: the tip is in the branch (the turn starts; deeper,
                                       # a steep branch's upper rim presses on the tip as it slides on)
    escape_depth: float = 0.002        # m: a tip this far outside every lumen went into a wall
    # The lean: the proximal bend that puts the tip on the parent's wall at the branch's azimuth.
    wall_offset: float = 0.0015        # m from the parent's wall to the tip's centreline (its radius and 0.5 mm)
    lean_gain: float = 20.0            # rad/s of proximal bend per m of the tip's distance from there
    lean_tolerance: float = 0.003      # m: the tip is on the wall (the aim is done)
    lean_hold_within: float = 0.012    # m under the ostium centre, along the parent, where a slide's lean holds
    slide_travel: float = 0.06         # m of advance (or pull-back) from the start before the entry fails
    depth: float = 0.025               # m past the ostium, at most, when the goal gives none
    advance_travel: float = 0.04       # m of advance after the turn, at most
    buckle_slack: float = 0.004        # m the stage may advance more than the tip before advancing stops
    back_out_travel: float = 0.08      # m of backing out bent, at most
    back_out_rate: float = 0.005       # m/s: along the wall the tip came by (at 10 mm/s its nose catches
                                       # the ostium's rim: 1.1 N in MuJoCo, against 0.4 N at 5 mm/s)
    pull_back_rate: float = 0.005      # m/s: from above, down the wall
    approach_within: float = 0.008     # m from the ostium centre where a slide slows to approach_rate (m/s)
    approach_rate: float = 0.005
    pull_back_wall_offset: float = -0.002  # m: pulled back, the lean presses the tip this far beyond the wall
    pull_back_lean_gain: float = 60.0  # rad/s per m: pulled back, the base's tilt changes fast
    catch_margin: float = -0.001       # m past the ostium where a pulled-back tip has caught in it
    exit_margin: float = 0.0005        # m inside the parent's lumen: the tip is back in it
    branch_clearance: float = 0.004    # m around a branch's lumen where the tip is still in it
    phase_timeout: float = 20.0        # s
    dwell_timeout: float = 3.0         # s in the branch without meeting the goal's depth
    inherited_force_margin: float = 0.2  # N backing out may add to a force the last goal left
    back_out_force: float = 0.5        # N: above it, the stage backs out while the turn is undone
    # Backing off: a wall force over ``back_off_force`` (the planner's) undoes the motion that raised it
    # (the last rates reversed, at ``back_off_share`` of them) until it falls under ``back_off_release``,
    # then the phase goes on: the force is kept low all the way, rather than pushed through to the limit
    back_off_force: float = 0.5        # N
    back_off_release: float = 0.25     # N
    back_off_share: float = 0.5
    back_offs_per_phase: int = 2       # more in one phase fail the attempt: this way in presses on a wall
    back_off_time: float = 2.0         # s a force may stay up while backing off before the attempt fails
    # m the tip may jump off the planner's predicted path along the wall (against its offset's average
    # over replan_window s) before the attempt is aimed again
    replan_distance: float = 0.015
    replan_window: float = 1.0
    max_replans: int = 2               # per goal; one more fails the attempt


class _EntryPath:
    """How the tip went into a branch: the slide's bends, the stage where the slide and the turn began."""

    def __init__(self, branch, slide_bend, slide_from):
        self.branch, self.slide_bend, self.slide_from = branch, slide_bend, slide_from
        self.turn_from = None     # m: the stage when the tip dropped into the ostium (None: it did not)


def usable_sample(q, insertion, tip_pose):
    """True when the bends, the stage and a 4x4 tip pose are all finite: a step may steer on them."""
    pose = np.asarray(tip_pose, dtype=float)
    return pose.shape == (4, 4) and bool(np.all(np.isfinite(pose))) and bool(np.all(np.isfinite(q))) \
        and math.isfinite(insertion)


@dataclass(frozen=True)
class Progress:
    """Where the tip is against the goal's branch (the action's feedback)."""
    distance_to_ostium: float    # m, from the tip to the ostium centre
    depth_past_ostium: float     # m along the branch axis (negative: short of it)
    heading_error: float         # rad, between the tip's heading and the branch axis


def progress(branch, tip_pose):
    pose = np.asarray(tip_pose, dtype=float)
    tip, heading = pose[:3, 3], pose[:3, 2]
    s, _ = branch_coordinates(branch, tip)
    return Progress(float(np.linalg.norm(tip - branch.point(branch.ostium))), s - branch.ostium,
                    heading_error(heading, local_tangent(branch, s)))


class Cannulator:
    """One goal at a time into a branch of ``vessel_map``; it remembers the way into the last one.

    ``begin`` starts a goal, ``step`` gives the rates for each sample, and
    once ``outcome`` is set the goal has ended (``message`` says why) and
    every step is zero. ``end`` ends a goal from outside (cancel, timeout,
    take-over). ``log``: a callable taking one line (why an attempt failed).
    """

    def __init__(self, model, vessel_map, settings=CannulationSettings(), log=None):
        self.model = model
        self.map = vessel_map
        self.settings = settings
        self.log = log or (lambda line: None)
        self.branches = {b.name: b for b in vessel_map.branches}
        self.vessels = {v.name: v for v in vessel_map.vessels}
        self._ostia = {}              # branch name -> OstiumGeometry (computed on first use)
        self.plans = {}               # branch name -> approach.Plan (planned on its first goal)
        self.phase = Phase.IDLE
        self.branch = None
        self.timeout = self.max_wall_force = math.inf   # s, N: the goal's limits
        self._began = 0.0             # s: when the goal began
        self._inherited_force = None  # N: above the limit at the goal's start (0: not; None: not seen)
        self.depth = 0.0              # m past the ostium the goal asks for (0: the map's entry rule)
        self.attempts = ()            # the goal's ways in (plan)
        self.attempt = 0              # index into attempts
        self.replans = 0              # times this goal's tip left the plan and was aimed again
        self.outcome = None           # Outcome once the goal ended
        self.message = ''
        self._phase_started = 0.0
        self._mark = 0.0              # m: the stage where the current phase started
        self._insertion = 0.0         # m: the stage at the last step
        self._depth_mark = 0.0        # m: the tip's depth along the branch when the advance began
        self._entry = None            # the way the tip went in on the last attempt (_EntryPath)
        self._reverse_step = 0        # how far back along it (_reverse_entry)
        self._backed_out = False
        self._met_since = None        # s: since when the tip meets the goal (DWELL)
        self._lean = np.zeros(model.n_dof)  # rad: the proximal bend that puts the tip on the wall
        self._dt = 0.0
        self._time = 0.0
        self._force = 0.0             # N: the wall force at the last step (0: not measured)
        self._last_rates = None       # (bend rates, stage rate) of the last step that moved on
        self._backing_off = False     # undoing the last rates while the wall force falls
        self._back_offs = 0           # times this phase backed off
        self._back_off_since = 0.0    # s: when the back-off now began
        self._q = np.zeros(model.n_dof)   # rad: the bends at the last step
        self._plan_offset = None

    # -- goals -----------------------------------------------------------

    @property
    def active(self):
        return self.outcome is None and self.phase is not Phase.IDLE

    @property
    def strategy(self):
        return self.attempts[self.attempt].strategy if self.attempt < len(self.attempts) else None

    def plan(self, branch):
        """(attempts, why not): the ways into ``branch`` the planner gives (approach.plan_approach), in order."""
        found = self.plans.get(branch.name)
        if found is None:
            found = self.plans[branch.name] = plan_approach(self.model, self.map, branch, self.settings,
                                                            self._ostium(branch))
        return found.attempts, found.reason.split(': ', 1)[-1]

    def plan_all(self):
        """Plan every target of the map now (a node does it at start, so that a goal starts at once)."""
        for branch in self.map.branches:
            if branch.target and branch.name != self.map.access:
                self.plan(branch)

    def begin(self, time, target, depth=0.0, timeout=math.inf, max_wall_force=math.inf):
        """Start a goal into branch ``target``; ``depth`` m past the ostium (0: the map's entry rule).

        The goal ends TIMEOUT after ``timeout`` s, and WALL_FORCE_EXCEEDED on a
        wall force (given to ``step``) above ``max_wall_force`` N. A target that
        is not a branch of the map, or one no way in reaches, ends the goal at
        once (``outcome`` set).
        """
        self.outcome, self.message = None, ''
        self.branch = self.branches.get(target)
        self.depth = max(0.0, float(depth))
        self.timeout, self.max_wall_force = float(timeout), float(max_wall_force)
        self._began, self._inherited_force = time, None
        self.attempt = self.replans = 0
        if self.branch is None or self.branch.name == self.map.access:
            names = sorted(b.name for b in self.map.branches if b.name != self.map.access)
            return self._end(time, Outcome.UNKNOWN_TARGET, f'{target!r} is not a branch of the map {names}')
        self.attempts, why = self.plan(self.branch)
        if not self.attempts:
            return self._end(time, Outcome.OUT_OF_REACH, f'{target} is out of reach: {why}')
        self._set(Phase.BACK_OUT, time)
        return None

    def end(self, time, outcome, message):
        """End the running goal from outside (a cancel, a timeout, the operator); the catheter holds."""
        if self.active:
            self._end(time, outcome, message)

    def _end(self, time, outcome, message):
        self.outcome, self.message = outcome, message
        self._set(Phase.DONE, time)
        return outcome

    def _set(self, phase, time, insertion=None):
        """Enter ``phase``; its stage travel counts from ``insertion`` (default: the stage now)."""
        self.phase, self._phase_started = phase, time
        self._backed_out, self._met_since = False, None
        self._back_offs, self._backing_off = 0, False
        self._plan_offset = None      # m: the tip less the predicted one, averaged over replan_window
        if phase in (Phase.BACK_OUT, Phase.AIM):
            # each leans afresh: the last slide's lean is in its _EntryPath, the aim starts from none
            self._lean = np.zeros_like(self._lean)
        self._reverse_step = 0
        self._mark = self._insertion if insertion is None else insertion

    def _fail(self, time, why):
        """This attempt failed: log it, then retry with the next way in or give up."""
        self.attempt += 1
        self.log(f'{self.branch.name}: attempt {self.attempt} failed: {why}')
        if self.attempt >= len(self.attempts):
            self._end(time, Outcome.GAVE_UP, f'{self.branch.name}: given up after {self.attempt} attempts: {why}')
        else:
            self._set(Phase.BACK_OUT, time)

    # -- geometry --------------------------------------------------------

    def _ostium(self, branch):
        """The branch's OstiumGeometry (cached)."""
        found = self._ostia.get(branch.name)
        if found is None:
            found = self._ostia[branch.name] = ostium_geometry(self.map, branch)
        return found

    def _ostium_height(self, branch):
        """m the stage advances from insertion 0 to bring a point level with the ostium centre (arc length
        along the parent's centreline)."""
        return self._ostium(branch).height

    def _start_insertion(self, branch, attempt):
        return start_insertion(self.model, self._ostium(branch), attempt)

    def _turns(self, branch):
        """(proximal bend, distal bend) rad of this attempt: the sum about the branch's turn."""
        return attempt_turns(self.model, branch, self.attempts[self.attempt])

    def _in_branch(self, branch, tip, margin=None):
        """The tip is in the branch's lumen, ``margin`` (default ``entry_margin``) m past the ostium."""
        margin = self.settings.entry_margin if margin is None else margin
        s, radial = branch_coordinates(branch, tip)
        return (branch.ostium + margin <= s <= branch.ostium + branch.length
                and radial <= float(branch.centreline.radius_at(s)))

    def _met(self, branch, tip, heading):
        """The goal's rule: in the branch heading along it, and (a goal depth given) that deep."""
        entered = branch_entered(branch, tip, heading, self.map.heading_tolerance)
        if not self.depth:
            return entered
        return entered and branch_coordinates(branch, tip)[0] - branch.ostium >= self.depth

    def _off_the_wall(self, branch, tip, on_the_wall=True, offset=None):
        """(m) Where the tip should be across the parent's lumen, less where it is, and how far (m) the tip
        is short of the ostium centre (along the parent's centreline, the way the catheter advances).
        Where: on its wall at the branch's azimuth, or (``on_the_wall`` False) on its centreline; across
        the lumen at the tip's foot on the centreline (its local tangent and radius)."""
        line = self.vessels[branch.parent].centreline
        ostium = self._ostium(branch)
        (s,), _ = line.project(tip)
        tangent = line.tangent_at(s)
        outward = ostium.outward - np.dot(ostium.outward, tangent) * tangent
        outward = outward / np.linalg.norm(outward)
        relative = tip - line.at(s)
        offset = self.settings.wall_offset if offset is None else offset
        radius = float(line.radius_at(np.clip(s, 0.0, line.length)))
        goal = (radius - offset) * outward if on_the_wall else np.zeros(3)
        below = ostium.height - stage_height(self.map, line, s)
        return goal - (relative - np.dot(relative, tangent) * tangent), below

    def _leaning_fully(self):
        """The lean is at the proximal segment's bend limit: it can do no more."""
        return float(np.linalg.norm(self._lean[:2])) >= float(self.model.max_bend[0]) - self.settings.bend_tolerance

    def _steer_lean(self, branch, tip, on_the_wall=True, offset=None, gain=None):
        """Lean the proximal segment towards where the tip should be (_off_the_wall); (m) how far off it is."""
        error, _ = self._off_the_wall(branch, tip, on_the_wall, offset)
        size = float(np.linalg.norm(error))
        if size > 0.0:
            gain = self.settings.lean_gain if gain is None else gain
            turn = min(gain * size, self.settings.max_bend_rate) * self._dt
            thetas = np.zeros(self.model.n_segments)
            thetas[0] = turn
            self._lean = self._lean + self.model.bend_towards(thetas, math.atan2(error[1], error[0]))
            self._lean = self.model.within_bend_limits(self._lean)
        return size

    def _leaned(self, q):
        """Bends ``q`` with the lean added to the proximal segment's (within the bend limits)."""
        return self.model.within_bend_limits(np.asarray(q, dtype=float) + self._lean)

    def _bend_towards(self, thetas, azimuth):
        return self.model.bend_towards(np.minimum(np.asarray(thetas, dtype=float), self.model.max_bend), azimuth)

    def _towards(self, q, insertion, q_goal, insertion_goal):
        """rates_towards, with the stage's goal kept within the map's insertion limits."""
        insertion_goal = float(np.clip(insertion_goal, *self.map.insertion_limits))
        return rates_towards(self.settings, q, insertion, q_goal, insertion_goal)

    # -- the phases ------------------------------------------------------
    # One method per phase a goal runs in (_PHASE_STEPS): (time, q, insertion, tip, heading) -> (bend
    # rates, insertion rate). Each ends on what the tip pose shows, or on its bound.

    def _way_in(self, turned=True):
        """This attempt's bends with the lean added: the distal segment towards the branch and, ``turned``,
        the proximal one too (the sum about the branch's turn)."""
        branch = self.branch
        proximal, distal = self._turns(branch)
        outward = self._ostium(branch).outward
        azimuth = math.atan2(outward[1], outward[0])
        return self._leaned(self._bend_towards([proximal if turned else 0.0, distal], azimuth))

    def _aim(self, time, q, insertion, tip, heading):
        """AIM: the distal bend towards the branch, the lean until the tip is on the parent's wall there."""
        s, branch = self.settings, self.branch
        elapsed = time - self._phase_started
        slide_bend = self._way_in(turned=False)   # with the lean as it was before this step steers it
        off = self._steer_lean(branch, tip)
        bend, insertion_rate, arrived = self._towards(q, insertion, slide_bend, self._mark)
        if (arrived and (off < s.lean_tolerance or self._leaning_fully())) or elapsed > s.phase_timeout:
            self._entry = _EntryPath(branch, slide_bend, insertion)
            from_above = self.attempts[self.attempt].strategy is Strategy.FROM_ABOVE
            self._set(Phase.PULL_BACK if from_above else Phase.SLIDE, time, insertion)
        return bend, insertion_rate

    def _slide(self, time, q, insertion, tip, heading):
        """SLIDE (advance up the wall) and PULL_BACK (pull back down it) until the tip drops into the ostium."""
        s, branch = self.settings, self.branch
        elapsed = time - self._phase_started
        slide_bend = self._way_in(turned=False)   # with the lean as it was before this step steers it
        upwards = self.phase is Phase.SLIDE
        # sliding up, the tip is in once well past the ostium; pulled back, it catches in the opening
        # and would be dragged out again: it is in once it is at the ostium, on the branch's axis
        if self._in_branch(branch, tip, None if upwards else s.catch_margin):
            self._entry.turn_from = insertion
            self._set(Phase.TURN, time, insertion)
            return np.zeros_like(q), 0.0
        if self._left_the_plan(time, insertion, tip):
            return np.zeros_like(q), 0.0
        travel = abs(insertion - self._mark)
        limit = self.map.insertion_limits[1 if upwards else 0]
        if travel > s.slide_travel or elapsed > s.phase_timeout \
                or abs(insertion - limit) <= s.insertion_tolerance:
            depth, _ = branch_coordinates(branch, tip)
            self._fail(time, f'the tip did not drop into the ostium in {travel * 1e3:.0f} mm of '
                             f'{"advance" if upwards else "pull-back"} (tip {(depth - branch.ostium) * 1e3:.0f} mm '
                             f'along the branch from the ostium)')
            return np.zeros_like(q), 0.0
        # sliding up, the lean holds near the ostium (it would pull the tip back out as it drops in);
        # pulled back, the base sinks into the access vessel's tilt: the lean keeps the tip on the wall
        if not upwards:
            self._steer_lean(branch, tip, offset=s.pull_back_wall_offset, gain=s.pull_back_lean_gain)
        elif self._off_the_wall(branch, tip)[1] > s.lean_hold_within:
            self._steer_lean(branch, tip)
        self._entry.slide_bend = slide_bend
        bend, _, _ = self._towards(q, insertion, slide_bend, insertion)
        if not upwards:
            return bend, -s.pull_back_rate
        # near the ostium slower: at full speed the tip's nose strikes the ostium's rim
        near = np.linalg.norm(tip - branch.point(branch.ostium)) < s.approach_within
        return bend, s.approach_rate if near else s.max_insertion_rate

    def _left_the_plan(self, time, insertion, tip):
        """True when the planner's tip has jumped off its predicted path along the wall by more than
        ``replan_distance`` (a push, a wall the map does not have): the attempt is aimed again from where
        the stage is (a replan; after ``max_replans`` in a goal the attempt fails). What counts is the
        tip's offset from the path less that offset's average over the last ``replan_window``: the slow
        drift of the model's error (the shaft's slack, a graft's wall) is no push."""
        s = self.settings
        plan = self.plans.get(self.branch.name)
        if not s.planner or plan is None or self.attempt >= len(plan.predictions):
            return False
        expected = plan.predictions[self.attempt].expected_tip(insertion)
        if expected is None:
            return False
        offset = tip - expected
        if self._plan_offset is None:
            self._plan_offset = offset
            return False
        off = float(np.linalg.norm(offset - self._plan_offset))
        self._plan_offset = self._plan_offset + min(1.0, self._dt / s.replan_window) * (offset - self._plan_offset)
        if off <= s.replan_distance:
            return False
        self.replans += 1
        if self.replans > s.max_replans:
            self._fail(time, f'the tip jumped off the planned path ({off * 1e3:.0f} mm) {self.replans} times')
        else:
            self.log(f'{self.branch.name}: the tip jumped {off * 1e3:.0f} mm off the planned path in '
                     f'{self.phase.value}: aiming again ({self.replans} of {s.max_replans})')
            self._set(Phase.AIM, time, insertion)
        return True

    def _turn(self, time, q, insertion, tip, heading):
        """TURN: the proximal bend on top of the lean (stage held) while the tip stays in the ostium."""
        s, branch = self.settings, self.branch
        elapsed = time - self._phase_started
        if not self._in_branch(branch, tip) and branch_coordinates(branch, tip)[0] < branch.ostium:
            self._fail(time, 'the tip fell out of the ostium while the proximal segment bent')
            return np.zeros_like(q), 0.0
        bend, insertion_rate, arrived = self._towards(q, insertion, self._way_in(), self._mark)
        if arrived or elapsed > s.phase_timeout:
            self._depth_mark = branch_coordinates(branch, tip)[0]
            self._set(Phase.ADVANCE, time, insertion)
        return bend, insertion_rate

    def _advance(self, time, q, insertion, tip, heading):
        """ADVANCE: into the branch until the tip is deep enough or no longer follows the stage."""
        s, branch = self.settings, self.branch
        elapsed = time - self._phase_started
        depth = self._depth_in_branch(time, tip)
        if depth is None:
            return np.zeros_like(q), 0.0
        bend, _, _ = self._towards(q, insertion, self._way_in(), insertion)
        # deep enough: pushing deeper only presses the body on the ostium's rim
        deep = self._met(branch, tip, heading) or depth >= branch.ostium + max(s.depth, self.depth)
        # the tip no longer follows the stage: the shaft buckles in the aorta
        stuck = (insertion - self._mark) - (depth - self._depth_mark) > s.buckle_slack
        if deep or stuck or insertion - self._mark > s.advance_travel or elapsed > s.phase_timeout \
                or insertion >= self.map.insertion_limits[1] - s.insertion_tolerance:
            self._set(Phase.DWELL, time, insertion)
            return bend, 0.0
        return bend, s.max_insertion_rate

    def _dwell(self, time, q, insertion, tip, heading):
        """DWELL: hold the tip in for ``dwell_time`` (the goal succeeds), or fail short of the goal."""
        s, branch = self.settings, self.branch
        elapsed = time - self._phase_started
        depth = self._depth_in_branch(time, tip)
        if depth is None:
            return np.zeros_like(q), 0.0
        bend, _, _ = self._towards(q, insertion, self._way_in(), insertion)
        if self._met(branch, tip, heading):
            if self._met_since is None:
                self._met_since = time
            if time - self._met_since >= s.dwell_time:
                self._end(time, Outcome.NONE, '')
            return bend, 0.0
        self._met_since = None
        if elapsed > s.dwell_timeout:
            self._fail(time, f'in the branch {(depth - branch.ostium) * 1e3:.0f} mm past the ostium, '
                             f'heading {math.degrees(heading_error(heading, local_tangent(branch, depth))):.1f} '
                             f'deg off its centreline: short of the goal')
            return np.zeros_like(q), 0.0
        return bend, 0.0

    def _depth_in_branch(self, time, tip):
        """m along the branch to the tip (ADVANCE, DWELL), or None: the tip left the branch, the attempt failed."""
        branch = self.branch
        depth, radial = branch_coordinates(branch, tip)
        if depth < branch.ostium or radial > 2.0 * float(branch.centreline.radius_at(depth)):
            self._fail(time, f'the tip left the branch ({(depth - branch.ostium) * 1e3:.0f} mm past the '
                             f'ostium, {radial * 1e3:.1f} mm off its axis)')
            return None
        return depth

    def _back_out(self, time, q, insertion, tip, heading):
        """BACK_OUT: out of the last branch by the way in reversed, straight, to the attempt's start."""
        s, branch, attempt = self.settings, self.branch, self.attempts[self.attempt]
        elapsed = time - self._phase_started
        zero = np.zeros_like(q)
        if self._entry is not None and not self._backed_out:
            bend, insertion_rate = self._reverse_entry(time, q, insertion)
            if bend is not None:
                return bend, insertion_rate
            self._backed_out = self._entry is None   # back where the slide began: straighten
        bent = np.max(np.abs(q)) > s.bend_tolerance
        if bent and not self._backed_out and not self._in_a_vessel(tip):
            # bends held: back until the tip is in a vessel's lumen again
            if insertion <= self.map.insertion_limits[0] + s.insertion_tolerance \
                    or self._mark - insertion > s.back_out_travel or elapsed > s.phase_timeout:
                self.log(f'{branch.name}: could not pull the tip back into a vessel; straightening')
                self._backed_out = True
            else:
                return zero, -s.max_insertion_rate
        self._backed_out = True
        # straight but for the lean that keeps the tip on the parent's axis: a catheter that comes
        # up an iliac leans on the far wall, and its tip, moved along that wall, drops into a branch
        # (from above the shaft comes down the vessel's centreline: nothing to lean off, and in a sac the
        # lean towards a far axis presses the body on the opposite wall)
        if not (s.planner and self.map.access_from_above):
            self._steer_lean(branch, tip, on_the_wall=False)
        bend, insertion_rate, arrived = self._towards(q, insertion, self._lean,
                                                      self._start_insertion(branch, attempt))
        if s.planner:   # to the start at the back-out rate: at full speed the body drags along the wall
            insertion_rate = float(np.clip(insertion_rate, -s.back_out_rate, s.back_out_rate))
        if arrived or (elapsed > s.phase_timeout and abs(insertion_rate) < 1e-9):
            self._set(Phase.AIM, time, insertion)
        return bend, insertion_rate

    def _reverse_entry(self, time, q, insertion):
        """Back out of the branch the last attempt went into along the way in, reversed.

        (bend rates, stage rate), or (None, None) when the tip is back where
        the entry began (the parent's lumen) and may straighten there.
        Undone last first: the advance (stage back, bends held), the turn
        (proximal bend back to the lean, stage held), the slide or pull-back
        (stage back to where it began with the lean and the distal bend held:
        the tip goes along the wall it came by; straightened at the ostium's
        rim, it swings back in). An entry whose tip never dropped in has
        nothing to undo: the tip straightens where it is (backed out with the
        lean held, the shaft wedges in the access vessel's bend: 15-20 N in
        MuJoCo).
        """
        s, e = self.settings, self._entry
        if time - self._phase_started > s.phase_timeout:
            self.log(f'{e.branch.name}: could not back out along the way in; straightening')
            self._entry = None
            return None, None
        if e.turn_from is None:
            self._entry = None
            return None, None
        if self._reverse_step == 0:
            if insertion <= e.turn_from + s.insertion_tolerance:
                self._reverse_step = 1
            else:
                return np.zeros_like(q), -s.max_insertion_rate
        if self._reverse_step == 1:
            bend, _, _ = self._towards(q, insertion, e.slide_bend, insertion)
            if np.max(np.abs(e.slide_bend - q)) > s.bend_tolerance:
                # the tip presses on the branch's wall as the proximal segment straightens: back it out first
                if self._force > s.back_out_force:
                    return np.zeros_like(q), -s.back_out_rate
                return bend, 0.0
            self._reverse_step = 2
        if abs(insertion - e.slide_from) > s.insertion_tolerance:
            bend, _, _ = self._towards(q, insertion, e.slide_bend, insertion)
            return bend, math.copysign(s.back_out_rate, e.slide_from - insertion)
        self._entry = None
        return None, None

    def _in_a_vessel(self, tip):
        """True when the tip is well inside a vessel's lumen and in no branch (safe to straighten)."""
        for branch in self.branches.values():
            s, radial = branch_coordinates(branch, tip)
            if s >= branch.ostium and radial <= float(branch.centreline.radius_at(s)) + self.settings.branch_clearance:
                return False
        for vessel in self.vessels.values():
            line = vessel.centreline
            (s,), (radial,) = line.project(tip)
            if radial <= float(line.radius_at(np.clip(s, 0.0, line.length))) - self.settings.exit_margin:
                return True
        return False

    # the step of each phase a goal runs in (IDLE and DONE step nothing: ``step`` returns zero before)
    _PHASE_STEPS = {Phase.BACK_OUT: _back_out, Phase.AIM: _aim, Phase.SLIDE: _slide, Phase.PULL_BACK: _slide,
                    Phase.TURN: _turn, Phase.ADVANCE: _advance, Phase.DWELL: _dwell}

    # -- the loop --------------------------------------------------------

    def over_a_limit(self, time, wall_force):
        """End the goal on its timeout or its wall-force limit; True if it did (``step`` checks it; a
        caller that holds instead of stepping, calls it itself).

        A goal that starts above its force limit (the last one left the
        catheter pressing on a wall) may back out of it: while it does, it
        ends only if the force rises above what it inherited.
        """
        if time - self._began > self.timeout:
            self._end(time, Outcome.TIMEOUT, f'not in {self.branch.name} after {self.timeout:.0f} s')
            return True
        if wall_force is None or not math.isfinite(wall_force):
            return False
        if self._inherited_force is None:
            # the planner's back-off relieves a force the last goal left over back_off_force: it may back out
            pressed = min(self.max_wall_force, self.settings.back_off_force) if self.settings.planner \
                else self.max_wall_force
            self._inherited_force = wall_force if wall_force > pressed else 0.0
        limit = self.max_wall_force
        if self.phase is Phase.BACK_OUT and self._inherited_force:
            limit = max(limit, self._inherited_force + self.settings.inherited_force_margin)
        elif self.phase is not Phase.BACK_OUT:
            self._inherited_force = 0.0
        if wall_force > limit:
            self._end(time, Outcome.WALL_FORCE_EXCEEDED,
                      f'{wall_force:.2f} N on a wall in {self.phase.value} (limit {limit:.2f} N)')
            return True
        return False

    def _back_off(self):
        """(bend rates, stage rate) that undo the last step's motion while the wall force is high, or None.

        The planner's rule (``settings.planner``): over ``back_off_force`` the
        last rates are reversed (at ``back_off_share``) until the force falls
        under ``back_off_release``. A phase that backs off more than
        ``back_offs_per_phase`` times, or whose force stays up for
        ``back_off_time`` (the motion did not raise it: the way in presses on
        a wall), fails the attempt. Backing out, the undone motion would go
        back in: the stage holds and the bends (the lean too) relax (a hooked
        tip pulled back drags on the rim); straight, the stage pulls back, at
        most ``back_out_travel``; a force that stays is the shaft's rest, and
        the back-out goes on. The reactive entry alone pushes on to the goal's
        limit, as it always did.
        """
        s = self.settings
        if not s.planner or self._last_rates is None or self.phase is Phase.DWELL:
            return None   # dwelling, nothing moves
        if self._force <= (s.back_off_release if self._backing_off else s.back_off_force):
            self._backing_off = False
            return None
        if not self._backing_off:
            self._backing_off, self._back_off_since = True, self._time
            self._back_offs += 1
        spent = self._back_offs > s.back_offs_per_phase or self._time - self._back_off_since > s.back_off_time
        if self.phase is Phase.BACK_OUT:
            if spent:
                return None
            self._lean = np.zeros_like(self._lean)
            if np.max(np.abs(self._q)) > s.bend_tolerance:
                return np.clip(-s.gain * self._q, -s.max_bend_rate, s.max_bend_rate), 0.0
            if self._insertion > self.map.insertion_limits[0] + s.insertion_tolerance \
                    and self._mark - self._insertion < s.back_out_travel:
                return np.zeros(self.model.n_dof), -s.back_out_rate
            return None
        if spent:
            why = (f'rose over {s.back_off_force:.2f} N {self._back_offs} times' if self._back_offs > s.back_offs_per_phase
                   else f'stayed over {s.back_off_release:.2f} N for {s.back_off_time:.0f} s backing off')
            self._fail(self._time, f'the wall force {why} in {self.phase.value}')
            return np.zeros(self.model.n_dof), 0.0
        bend, stage = self._last_rates
        if not np.any(bend) and not stage:
            return None   # it held still: nothing to undo (the phase's own rule acts)
        return -s.back_off_share * bend, -s.back_off_share * stage

    def step(self, time, q, insertion, tip_pose, wall_force=None):
        """Rates (bend rates rad/s, insertion rate m/s) for this sample.

        ``tip_pose``: the measured 4x4 tip pose in catheter_base (its z axis
        the heading). A pose that is not finite holds still (zero rates).
        ``wall_force``: the largest wall contact now, N (None: not measured).
        """
        q = np.asarray(q, dtype=float)
        zero = (np.zeros_like(q), 0.0)
        self._dt = float(np.clip(time - self._time, 0.0, 0.1)) if self._time else 0.0
        self._time = time
        self._insertion, self._q = float(insertion), q
        self._force = float(wall_force) if wall_force is not None and math.isfinite(wall_force) else 0.0
        if not self.active or self.over_a_limit(time, wall_force) or not usable_sample(q, insertion, tip_pose):
            return zero
        pose = np.asarray(tip_pose, dtype=float)
        tip, heading = pose[:3, 3], pose[:3, 2]
        if self.phase in (Phase.SLIDE, Phase.PULL_BACK, Phase.TURN, Phase.ADVANCE) \
                and wall_depth(self.map, tip) > self.settings.escape_depth:
            self._fail(time, f'the tip is {wall_depth(self.map, tip) * 1e3:.1f} mm into a wall ({self.phase.value})')
            return zero
        backed_off = self._back_off()
        if backed_off is not None:
            return backed_off
        bend, insertion_rate = self._PHASE_STEPS[self.phase](self, time, q, insertion, tip, heading)
        if not self.active:
            return zero
        self._last_rates = (np.asarray(bend, dtype=float), float(insertion_rate))
        return np.clip(bend, -self.settings.max_bend_rate, self.settings.max_bend_rate), \
            float(np.clip(insertion_rate, -self.settings.max_insertion_rate, self.settings.max_insertion_rate))

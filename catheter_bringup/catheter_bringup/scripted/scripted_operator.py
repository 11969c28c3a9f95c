"""The scripted clinician of the demo: steers into every target of a scene, in the scene's order. No rclpy.

Without a tip pose it works like a surgeon in the paper's bend mode (one
stick per segment) with the stage's forward/back: it knows where the
catheter must be for each target (``plan_session``, the model's inverse
kinematics), commands bending rates and insertion rate towards it, watches
the measured state, and after each target straightens, backs out and goes
on to the next. Closed loop on the measured configuration, so the session
reaches its targets however the machine's timing varies.

With a measured tip pose (the physics backend, or a tracker: the walls, not
the model, decide where the tip goes) it closes its loop on the tip:

- a ring: back out of the previous ring with the bends held (the body would
  drag through it if it straightened there), straighten, bring the tip
  ``ring_approach`` behind the ring's plane, make the bend of the plan's
  waypoint there, then advance through the ring while steering the bend so
  that the tip's predicted crossing point is the ring's centre;
- a branch: it asks navigator_node for it (``goal``: a ``cannulate`` goal
  is due, its node sends it and commands nothing while it runs), is told
  how the goal ended (``goal_ended``), then holds until the evaluator has
  counted the branch. plan_session orders the branches after the rings,
  so once it cannulates the operator never steers again.

A target it cannot reach is given up (``gave_up`` says why) and the next
one begins.
"""

import enum
from dataclasses import dataclass

import numpy as np

from catheter_kinematics.inverse import solve_tip_pose
from catheter_navigation.cannulation import Outcome, usable_sample
from catheter_navigation.planning import NO_POSE, plan_branch_entry, why_unplanned
from catheter_navigation.steering import SteeringSettings, rates_towards


class Phase(enum.Enum):
    APPROACH = 'approach'    # the plan: bend and insert towards the planned pose; a ring on the tip: straight,
                             # the tip ring_approach behind its plane
    BEND = 'bend'            # a ring on the tip: make the waypoint's bend (stage held)
    THREAD = 'thread'        # a ring on the tip: advance through, steering the crossing point
    CANNULATE = 'cannulate'  # a branch on the tip: navigator_node's cannulate goal enters it
    DWELL = 'dwell'          # hold at the target until the evaluator has counted it
    BACK_OUT = 'back_out'    # before the next target: the plan straight and home; on the tip, bent behind
                             # the last ring's plane, then straight
    DONE = 'done'


UNPLANNED = NO_POSE


@dataclass(frozen=True)
class Waypoint:
    target: str              # the scene target this waypoint reaches
    configuration: np.ndarray  # bending vectors (u1, v1, ...), rad (None: no kinematic pose reaches it)
    insertion: float         # m
    why: str = ''            # no configuration: why not


@dataclass(frozen=True)
class OperatorSettings(SteeringSettings):
    home_insertion: float = 0.0        # m: where the plan backs out to
    # Rings on the tip.
    ring_approach: float = 0.03        # m: the approach ends with the tip this far behind the ring's plane
    ring_overshoot: float = 0.02       # m past the plane before a threading fails
    ring_clearance: float = 0.01       # m behind a ring's plane to back out to
    crossing_gain: float = 1.5         # 1/s: bend correction per m of predicted crossing error
    ring_attempts: int = 2
    phase_timeout: float = 20.0        # s
    # Branches on the tip.
    count_wait: float = 3.0            # s after a goal entered a branch to wait for the evaluator to count it


def plan_session(model, scene, ring_lead=0.01, keep_unplanned_branches=False):
    """One waypoint per target, in the scene's order.

    A branch: the planned entry pose. A ring: the tip ``ring_lead`` m past
    the ring's plane, at its centre, heading along its normal (the operator
    approaches with the stage, so the tip crosses the plane inside).
    Raises ValueError naming a target no pose reaches, but for a branch with
    ``keep_unplanned_branches``: its waypoint then has no configuration
    (None), navigator_node may still enter it on the tip, and the plan
    gives it up.
    """
    waypoints = []
    start = np.concatenate([np.zeros(model.n_dof), [np.mean(scene.insertion_limits)]])
    for ring in scene.rings:
        q, insertion, error = solve_tip_pose(model, ring.center + ring_lead * ring.normal, ring.normal,
                                             scene.insertion_limits, start, heading_weight=0.005)
        if error > 0.25 * ring.inner_radius:
            raise ValueError(f'{ring.name}: no pose puts the tip through it (error {error:.4f} m)')
        waypoints.append(Waypoint(ring.name, q, insertion))
        start = np.concatenate([q, [insertion]])
    for branch in scene.branches:
        if not branch.target:
            continue
        plan = plan_branch_entry(model, scene, branch)
        why = '' if plan is not None else why_unplanned(scene, branch, model)
        if plan is None and not keep_unplanned_branches:
            raise ValueError(f'{branch.name}: {why}')
        waypoints.append(Waypoint(branch.name, *(plan or (None, None)), why))
    return waypoints


class ScriptedOperator:
    """Turns the measured state into bend and insertion rates, waypoint by waypoint.

    ``waypoints``: the plan (``plan_session``); its order is the order of the
    targets, its rings' bends the start of each threading. Without a tip
    pose rings are threaded in one sweep (the stage keeps moving forward
    from ring to ring), and branches need a back-out (``back_out_between``:
    straighten, back to ``home_insertion``) between them.

    With ``model`` and ``scene``, a session whose first step has a measured
    ``tip_pose`` closes its loop on the tip (the module's docstring). It
    decides once, at the first step: either every step has a tip pose or
    none has. ``log``: a callable taking one line (a failed attempt, a target
    given up).
    """

    def __init__(self, waypoints, settings=OperatorSettings(), back_out_between=True, model=None, scene=None,
                 log=None):
        self.waypoints = list(waypoints)
        self.settings = settings
        self.back_out_between = back_out_between
        self.model, self.scene = model, scene
        self.log = log or (lambda line: None)
        self.rings = {r.name: r for r in scene.rings} if scene is not None else {}
        self.on_the_tip = None        # decided at the first step: steering on the measured tip pose
        self.index = 0
        self.attempt = 0              # ring attempts at the current target
        self.gave_up = {}             # target -> why
        self.phase = Phase.APPROACH if self.waypoints else Phase.DONE
        self._phase_started = 0.0
        self._mark = 0.0              # m: the stage where the current phase started
        self._backed_out = False
        self._last_ring = None        # the last ring reached
        self._insertion = 0.0         # m: the stage at the last step
        self._correction = None       # ring: the bend correction of the crossing loop
        self._dt = 0.0
        self._time = 0.0

    # -- bookkeeping -----------------------------------------------------

    @property
    def current(self):
        return self.waypoints[self.index] if self.index < len(self.waypoints) else None

    @property
    def at_a_branch(self):
        """The current target is a branch (on the tip, navigator_node's: the goal, and the dwell after it)."""
        return self.current is not None and self.current.target not in self.rings

    @property
    def goal(self):
        """The branch whose cannulate goal is due or running (navigator_node steers), or None."""
        return self.current.target if self.phase is Phase.CANNULATE else None

    def goal_ended(self, time, outcome, message):
        """How the cannulate goal for ``goal`` ended (a catheter_navigation.cannulation.Outcome)."""
        if self.phase is not Phase.CANNULATE:
            return
        if outcome is Outcome.NONE:
            self._set(Phase.DWELL, time)
        else:
            self._give_up(time, f'{outcome.name}: {message}')

    def _set(self, phase, time, insertion=None):
        """Enter ``phase``; its stage travel counts from ``insertion`` (default: the stage now)."""
        self.phase, self._phase_started = phase, time
        self._backed_out = False
        self._mark = self._insertion if insertion is None else insertion

    def _begin_target(self, time):
        self.attempt = 0
        w = self.current
        if w is None:
            self._set(Phase.DONE, time)
        elif w.target in self.rings:
            self._set(Phase.BACK_OUT, time)
        else:
            self._set(Phase.CANNULATE, time)

    def _next_target(self, time):
        self.index += 1
        self._begin_target(time)

    def _give_up(self, time, why):
        self.gave_up[self.current.target] = why
        self.log(f'{self.current.target}: given up: {why}')
        self._next_target(time)

    def _fail(self, time, why):
        """This ring attempt failed: log it, then retry or give the ring up."""
        w = self.current
        self.attempt += 1
        self.log(f'{w.target}: attempt {self.attempt} failed: {why}')
        if self.attempt >= self.settings.ring_attempts:
            self._give_up(time, why)
        else:
            self._set(Phase.BACK_OUT, time)

    def _towards(self, q, insertion, q_goal, insertion_goal):
        """rates_towards, with the stage's goal kept within the scene's insertion limits."""
        insertion_goal = float(np.clip(insertion_goal, *self.scene.insertion_limits))
        return rates_towards(self.settings, q, insertion, q_goal, insertion_goal)

    # -- the loop --------------------------------------------------------

    def step(self, time, q, insertion, reached, tip_pose=None):
        """Rates (bend rates rad/s, insertion rate m/s) for this sample.

        ``reached`` is the set of targets the evaluator has counted so far.
        ``tip_pose`` (4x4, catheter_base, its z axis the heading): the
        measured tip; a pose that is not finite holds still (zero rates).
        While a ``goal`` is due or running the rates are zero and are not
        the operator's to send: navigator_node commands the catheter.
        """
        q = np.asarray(q, dtype=float)
        if self.on_the_tip is None:
            self.on_the_tip = tip_pose is not None and self.model is not None and self.scene is not None
            if self.on_the_tip and self.waypoints:
                self._begin_target(time)
        if self.on_the_tip:
            return self._step_on_the_tip(time, q, insertion, reached, tip_pose)
        return self._step_planned(time, q, insertion, reached)

    def _step_planned(self, time, q, insertion, reached):
        """The kinematic plan, closed loop on the measured configuration only."""
        zero = (np.zeros_like(q), 0.0)
        if self.phase is Phase.DONE:
            return zero
        s = self.settings
        waypoint = self.current
        if waypoint.configuration is None:   # a branch only the navigator on the tip could try
            self.gave_up[waypoint.target] = f'the kinematic plan: {waypoint.why or UNPLANNED}'
            self.log(f'{waypoint.target}: given up: {self.gave_up[waypoint.target]}')
            self.index += 1
            self.phase = Phase.DONE if self.current is None else Phase.BACK_OUT
            return zero
        if self.phase is Phase.APPROACH:
            bend, insertion_rate, arrived = rates_towards(s, q, insertion, waypoint.configuration,
                                                          waypoint.insertion)
            if waypoint.target in reached or arrived:
                self._set(Phase.DWELL, time, insertion)
            return bend, insertion_rate
        if self.phase is Phase.DWELL:
            if waypoint.target in reached and time - self._phase_started >= s.dwell_time:
                self.index += 1
                if self.current is None:
                    self.phase = Phase.DONE
                else:
                    self.phase = Phase.BACK_OUT if self.back_out_between else Phase.APPROACH
            return zero
        # BACK_OUT: straight and back, then on to the next target.
        bend, insertion_rate, arrived = rates_towards(s, q, insertion, np.zeros_like(q), s.home_insertion)
        if arrived:
            self.phase = Phase.APPROACH
        return bend, insertion_rate

    def _step_on_the_tip(self, time, q, insertion, reached, tip_pose):
        zero = (np.zeros_like(q), 0.0)
        self._dt = float(np.clip(time - self._time, 0.0, 0.1)) if self._time else 0.0
        self._time = time
        self._insertion = float(insertion)
        if self.phase in (Phase.DONE, Phase.CANNULATE) or not usable_sample(q, insertion, tip_pose):
            return zero
        pose = np.asarray(tip_pose, dtype=float)
        waypoint = self.current
        if waypoint.target in self.rings:
            bend, insertion_rate = self._step_ring(time, q, insertion, reached, pose[:3, 3], pose[:3, 2],
                                                   self.rings[waypoint.target], waypoint)
        else:
            bend, insertion_rate = self._step_branch(time, reached, waypoint.target)
        if self.phase is Phase.DONE:
            return zero
        return np.clip(bend, -self.settings.max_bend_rate, self.settings.max_bend_rate), \
            float(np.clip(insertion_rate, -self.settings.max_insertion_rate, self.settings.max_insertion_rate))

    # -- branches --------------------------------------------------------

    def _step_branch(self, time, reached, name):
        """DWELL: the goal entered the branch; on once the evaluator has counted it."""
        if name in reached:
            self._next_target(time)
        elif time - self._phase_started > self.settings.count_wait:
            self._give_up(time, 'the navigator entered it, but task_node did not count it')
        return np.zeros(self.model.n_dof), 0.0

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
        s, P = self.settings, Phase
        zero = np.zeros_like(q)
        elapsed = time - self._phase_started
        # the stage position that puts the tip of the waypoint's bend ring_approach behind the plane
        tip_at_zero = self.model.tip_pose(waypoint.configuration, 0.0)[:3, 3]
        along = max(float(ring.normal[2]), 0.3)   # the stage moves along catheter_base z
        approach_insertion = (-float(np.dot(tip_at_zero - ring.center, ring.normal)) - s.ring_approach) / along
        if self.phase is P.BACK_OUT:
            ahead = [r for r in (self._last_ring, ring)
                     if r is not None and self._behind(r, tip) > -s.ring_clearance]
            bent = np.max(np.abs(q)) > s.bend_tolerance
            if bent and ahead and not self._backed_out and elapsed < s.phase_timeout \
                    and insertion > self.scene.insertion_limits[0] + s.insertion_tolerance:
                return zero, -s.max_insertion_rate
            self._backed_out = True
            bend, insertion_rate, arrived = self._towards(q, insertion, zero, insertion)
            if arrived:
                self._set(P.APPROACH, time, insertion)
            return bend, insertion_rate
        if self.phase is P.APPROACH:
            bend, insertion_rate, arrived = self._towards(q, insertion, zero, approach_insertion)
            if arrived:
                self._correction = np.zeros_like(q)
                self._set(P.BEND, time, insertion)
            return bend, insertion_rate
        q_goal = self.model.within_bend_limits(waypoint.configuration + self._correction)
        if self.phase is P.BEND:
            bend, insertion_rate, arrived = self._towards(q, insertion, q_goal, self._mark)
            if arrived or elapsed > s.phase_timeout:
                self._set(P.THREAD, time, insertion)
            return bend, insertion_rate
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

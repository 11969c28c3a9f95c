"""The scripted operator on the physical catheter: closed loop on the measured tip pose.

On the physics backend the catheter touches the vessel walls and cannot pass
through them, so the kinematic model's inverse kinematics (``planning``) no
longer says where the tip ends up. This operator watches the tip pose (as an
electromagnetic tracker, or a clinician on fluoroscopy, would). No rclpy here.

A branch: the navigator's logic enters it
(:class:`catheter_navigation.cannulation.Cannulator`, as navigator_node's
``cannulate`` action does), then the operator holds until the evaluator has
counted it. A goal that fails gives the target up (``gave_up`` says why).

A ring: back out of the previous ring with the bends held (the body would
drag through it if it straightened there), straighten, bring the tip
``ring_approach`` behind the ring's plane, make the bend of the kinematic
plan's waypoint there, then advance through the ring while steering the bend
so that the tip's predicted crossing point is the ring's centre.
"""

import enum
from dataclasses import dataclass

import numpy as np

from catheter_navigation.cannulation import CannulationSettings, Cannulator, Outcome, usable_sample
from catheter_navigation.steering import rates_towards


class GuidedPhase(enum.Enum):
    CANNULATE = 'cannulate'  # branch: the navigator's logic enters it
    BACK_OUT = 'back_out'    # ring: back out bent behind the last ring's plane
    APPROACH = 'approach'    # ring: straight, tip ring_approach behind the ring's plane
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
    # Rings.
    ring_approach: float = 0.03        # m: the approach ends with the tip this far behind the ring's plane
    ring_overshoot: float = 0.02       # m past the plane before a threading fails
    ring_clearance: float = 0.01       # m behind a ring's plane to back out to
    crossing_gain: float = 1.5         # 1/s: bend correction per m of predicted crossing error
    ring_attempts: int = 2
    # Every phase.
    phase_timeout: float = 20.0        # s
    dwell_timeout: float = 3.0         # s at a target without the evaluator counting it
    cannulation: CannulationSettings = CannulationSettings()   # branches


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
        self.cannulator = Cannulator(model, scene, settings.cannulation, self.log)
        self.index = 0
        self.attempt = 0
        self.gave_up = {}             # target -> why
        self.phase = GuidedPhase.DONE
        self._phase_started = 0.0
        self._mark = 0.0              # m: the stage where the current phase started
        self._backed_out = False
        self._last_ring = None        # the last ring reached
        self._insertion = 0.0         # m: the stage at the last step
        self._correction = None       # ring: the bend correction of the crossing loop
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
        self._backed_out = False
        self._mark = self._insertion if insertion is None else insertion

    def _begin_target(self, time):
        self.attempt = 0
        w = self.current
        if w is None:
            self._set(GuidedPhase.DONE, time)
        elif w.target in self.rings:
            self._set(GuidedPhase.BACK_OUT, time)
        else:
            self._set(GuidedPhase.CANNULATE, time)
            if self.cannulator.begin(time, w.target) is not None:
                self._give_up(time, self.cannulator.message)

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
            self._set(GuidedPhase.BACK_OUT, time)

    def _towards(self, q, insertion, q_goal, insertion_goal):
        """rates_towards, with the stage's goal kept within the scene's insertion limits."""
        insertion_goal = float(np.clip(insertion_goal, *self.scene.insertion_limits))
        return rates_towards(self.settings, q, insertion, q_goal, insertion_goal)

    # -- branches --------------------------------------------------------

    def _step_branch(self, time, q, insertion, reached, tip_pose, name):
        zero = np.zeros_like(q), 0.0
        if self.phase is GuidedPhase.CANNULATE:
            rates = self.cannulator.step(time, q, insertion, tip_pose)
            if self.cannulator.outcome is Outcome.NONE:
                self._set(GuidedPhase.DWELL, time, insertion)
            elif self.cannulator.outcome is not None:
                self._give_up(time, self.cannulator.message)
            else:
                return rates
            return zero
        # DWELL: in, and held until the evaluator has counted it
        elapsed = time - self._phase_started
        if name in reached and elapsed >= self.settings.dwell_time:
            self._next_target(time)
        elif name not in reached and elapsed > self.settings.dwell_timeout:
            self._give_up(time, 'entered, but not counted by the evaluator')
        return zero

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
        if self.phase is GuidedPhase.DONE or not usable_sample(q, insertion, tip_pose):
            return zero
        pose = np.asarray(tip_pose, dtype=float)
        waypoint = self.current
        if waypoint.target in self.rings:
            bend, insertion_rate = self._step_ring(time, q, insertion, reached, pose[:3, 3], pose[:3, 2],
                                                   self.rings[waypoint.target], waypoint)
        else:
            bend, insertion_rate = self._step_branch(time, q, insertion, reached, pose, waypoint.target)
        if self.phase is GuidedPhase.DONE:
            return zero
        return np.clip(bend, -self.settings.max_bend_rate, self.settings.max_bend_rate), \
            float(np.clip(insertion_rate, -self.settings.max_insertion_rate, self.settings.max_insertion_rate))

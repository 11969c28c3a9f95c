"""The scripted operator of the demo: steers into every target of a scene.

It works like a surgeon in the paper's bend mode (one stick per segment)
with the stage's forward/back: it knows where the catheter must be for each
target (``planning``), commands bending rates and insertion rate towards it,
watches the measured state, and after each target straightens, backs out and
goes on to the next. Closed loop on the measured configuration, so the
session reaches its targets however the machine's timing varies.

Given the model and the scene, it also carries the tip-guided strategy of
``guided_entry`` (for the physics backend, where the walls decide where the
tip goes: rings threaded on the tip, branches entered by the navigator's
``Cannulator``): a step with a measured ``tip_pose`` is steered by it. Without a
tip pose it is the kinematic plan above, unchanged. No rclpy.
"""

import enum
from dataclasses import dataclass

import numpy as np

from catheter_kinematics.inverse import solve_tip_pose
from catheter_navigation.cannulation import CannulationSettings
from catheter_navigation.planning import plan_branch_entry
from catheter_navigation.steering import rates_towards
from catheter_bringup.scripted.guided_entry import GuidedOperator, GuidedPhase, GuidedSettings


class Phase(enum.Enum):
    APPROACH = 'approach'    # bend and insert towards the planned pose
    DWELL = 'dwell'          # hold at the target until the evaluator has seen it
    BACK_OUT = 'back_out'    # straighten and back out before the next target
    DONE = 'done'


# The tip-guided strategy's phases, as the coarse phases of this operator.
_COARSE = {GuidedPhase.DWELL: Phase.DWELL, GuidedPhase.DONE: Phase.DONE,
           GuidedPhase.BACK_OUT: Phase.BACK_OUT}


@dataclass(frozen=True)
class Waypoint:
    target: str              # the scene target this waypoint reaches
    configuration: np.ndarray  # bending vectors (u1, v1, ...), rad
    insertion: float         # m


@dataclass(frozen=True)
class OperatorSettings:
    gain: float = 2.0               # 1/s: rate = gain * error
    max_bend_rate: float = 0.5      # rad/s per bending-vector component
    max_insertion_rate: float = 0.01  # m/s
    bend_tolerance: float = 0.01    # rad: close enough to a planned bend
    insertion_tolerance: float = 0.0005  # m
    dwell_time: float = 0.5         # s at a target before moving on
    home_insertion: float = 0.0     # m: where to back out to


def plan_session(model, scene, ring_lead=0.01):
    """One waypoint per target, in the scene's order.

    A branch: the planned entry pose. A ring: the tip ``ring_lead`` m past
    the ring's plane, at its centre, heading along its normal (the operator
    approaches with the stage, so the tip crosses the plane inside).
    Raises ValueError naming a target no pose reaches.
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
        if plan is None:
            raise ValueError(f'{branch.name}: no pose within the bend and insertion limits enters it')
        waypoints.append(Waypoint(branch.name, *plan))
    return waypoints


class ScriptedOperator:
    """Turns the measured state into bend and insertion rates, waypoint by waypoint.

    Rings are threaded in one sweep: the operator keeps the stage moving
    forward from ring to ring without backing out. Branches need a back-out
    (straighten, back to ``home_insertion``) between them.

    With ``model`` and ``scene``, a step given the measured ``tip_pose``
    is steered by :class:`~catheter_bringup.scripted.guided_entry.GuidedOperator`
    (``guided``; ``log`` takes its lines on failed attempts); ``phase`` and
    ``current`` then follow it. Decide once per session: either every step
    has a tip pose or none has.
    """

    def __init__(self, waypoints, settings=OperatorSettings(), back_out_between=True, model=None, scene=None,
                 log=None):
        self.waypoints = list(waypoints)
        self.settings = settings
        self.back_out_between = back_out_between
        self.index = 0
        self.phase = Phase.APPROACH if self.waypoints else Phase.DONE
        self._dwell_started = None
        self.guided = None
        if model is not None and scene is not None:
            self.guided = GuidedOperator(model, scene, self.waypoints, GuidedSettings(
                max_bend_rate=settings.max_bend_rate, max_insertion_rate=settings.max_insertion_rate,
                dwell_time=settings.dwell_time, cannulation=CannulationSettings(
                    max_bend_rate=settings.max_bend_rate, max_insertion_rate=settings.max_insertion_rate)), log)

    @property
    def current(self):
        return self.waypoints[self.index] if self.index < len(self.waypoints) else None

    def step(self, time, q, insertion, reached, tip_pose=None):
        """Rates (bend rates rad/s, insertion rate m/s) for this sample.

        ``reached`` is the set of targets the evaluator has counted so far.
        ``tip_pose`` (4x4, catheter_base): the measured tip, from the physics
        backend; with it (and a model and scene given) the tip-guided
        strategy steers.
        """
        if tip_pose is not None and self.guided is not None:
            bend, insertion_rate = self.guided.step(time, q, insertion, reached, tip_pose)
            self.index = self.guided.index
            self.phase = _COARSE.get(self.guided.phase, Phase.APPROACH)
            return bend, insertion_rate
        q = np.asarray(q, dtype=float)
        zero = (np.zeros_like(q), 0.0)
        if self.phase is Phase.DONE:
            return zero
        s = self.settings
        waypoint = self.current
        if self.phase is Phase.APPROACH:
            bend, insertion_rate, arrived = rates_towards(s, q, insertion, waypoint.configuration,
                                                          waypoint.insertion)
            if waypoint.target in reached or arrived:
                self.phase, self._dwell_started = Phase.DWELL, time
            return bend, insertion_rate
        if self.phase is Phase.DWELL:
            if waypoint.target in reached and time - self._dwell_started >= s.dwell_time:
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

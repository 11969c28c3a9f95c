"""The navigator's logic on the physical catheter without ROS: the offline loop of the evaluation and tests.

Every ``DT`` the navigator's rates are integrated into the configuration
(bends clipped to their limits) and the insertion (clipped to the map's
travel), the physics steps, and the next sample's tip pose and contacts
come back: what navigator_node does over sim_node, with the graph's
transport taken out, so that many anatomies fit in minutes.
"""

from dataclasses import dataclass

import numpy as np

from catheter_navigation.cannulation import Outcome, progress
from catheter_navigation.goal_record import GoalRecord
from catheter_navigation.scene_choice import access_wall_name

DT = 0.01   # s, the command period


@dataclass
class GoalResult:
    target: str
    outcome: Outcome
    message: str
    time: float               # s of simulated time
    path_length: float        # m
    max_wall_force: float     # N
    mean_wall_force: float    # N
    safe_share: float         # share of samples at or under 2 N
    depth_past_ostium: float  # m
    heading_error: float      # rad
    attempts: int
    max_penetration: float    # m


class OfflineLoop:
    """The physical catheter and the stage, commanded by rates (as kinematics_node and sim_node would)."""

    def __init__(self, physical, vessel_map):
        self.physical, self.map = physical, vessel_map
        self.model = physical.kinematics
        self.q, self.insertion, self.time = np.zeros(self.model.n_dof), 0.0, 0.0
        self.sample = physical.step(self.model.racks_from_configuration(self.q), self.insertion, DT)

    def wall_force(self):
        """The largest contact force on the map's walls but the access vessel's (the shaft rests there)."""
        return max((c.force for c in self.sample.contacts if c.wall != access_wall_name(self.map)), default=0.0)

    def advance(self, bend, insertion_rate):
        self.q = self.model.within_bend_limits(self.q + np.asarray(bend) * DT)
        self.insertion = float(np.clip(self.insertion + insertion_rate * DT, *self.map.insertion_limits))
        self.sample = self.physical.step(self.model.racks_from_configuration(self.q), self.insertion, DT)
        self.time += DT


def run_goal(loop, cannulator, target, depth=0.0, timeout=60.0, max_wall_force=1.0):
    """One cannulate goal on ``loop`` as navigator_node runs it; a GoalResult."""
    record = GoalRecord(loop.time)
    penetration = 0.0
    cannulator.begin(loop.time, target, depth, timeout, max_wall_force)
    while cannulator.active:
        pose = loop.sample.tip_pose
        force = loop.wall_force()
        record.add_tip(pose[:3, 3])
        record.add_force(force)
        shaft_wall = access_wall_name(loop.map)
        penetration = max([penetration] + [c.penetration for c in loop.sample.contacts if c.wall != shaft_wall])
        bend, insertion_rate = cannulator.step(loop.time, loop.q, loop.insertion, pose, force)
        loop.advance(bend, insertion_rate)
    branch = cannulator.branch
    where = progress(branch, loop.sample.tip_pose) if branch is not None else None
    return GoalResult(target, cannulator.outcome, cannulator.message, record.elapsed(loop.time), record.path_length,
                      record.max_force, record.mean_force, record.safe_share,
                      where.depth_past_ostium if where else float('nan'),
                      where.heading_error if where else float('nan'),
                      min(cannulator.attempt + 1, len(cannulator.attempts)), penetration)

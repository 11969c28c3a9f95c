"""The physics against the kinematics and the paper's bench: figures the tests and the bench share.

No rclpy. Each function drives a :class:`PhysicalCatheter` the way kinematics_node
would (a ramp of the racks to a configuration, then a hold) and compares.
"""

import math
from dataclasses import dataclass

import numpy as np

from catheter_navigation.lumen import wall_depths

RAMP_TIME = 0.5     # s from straight to the configuration (about 1.3 rad/s at the bend limits)
SETTLE_TIME = 0.5   # s of hold before the comparison
STEP = 0.01         # s per call, as sim_node's 100 Hz


def random_configurations(kinematics, count, seed=0):
    """``count`` configurations up to the bend limits: the limit itself first, then uniform bends."""
    rng = np.random.default_rng(seed)
    configurations = []
    for i in range(count):
        fraction = np.ones(kinematics.n_segments) if i < 4 else rng.uniform(0.0, 1.0, kinematics.n_segments)
        theta = fraction * kinematics.max_bend
        phi = rng.uniform(-math.pi, math.pi, kinematics.n_segments)
        configurations.append(np.column_stack([theta * np.cos(phi), theta * np.sin(phi)]).ravel())
    return configurations


def settle(catheter, q, insertion=0.0):
    """Ramp the racks from straight to ``q`` and hold; the last PhysicsSample."""
    catheter.engine.reset()
    racks = catheter.kinematics.racks_from_configuration(q)
    steps = int(round((RAMP_TIME + SETTLE_TIME) / STEP))
    ramp = int(round(RAMP_TIME / STEP))
    sample = None
    for k in range(steps):
        sample = catheter.step(racks * min(1.0, (k + 1) / ramp), insertion, STEP)
    return sample


def tip_errors(catheter, q):
    """(position error m, heading error rad) of the physical tip against the model's tip for ``q``."""
    sample = settle(catheter, q)
    model = catheter.kinematics.tip_pose(q)
    heading = float(np.clip(np.dot(model[:3, 2], sample.tip_pose[:3, 2]), -1.0, 1.0))
    return float(np.linalg.norm(model[:3, 3] - sample.tip_pose[:3, 3])), math.acos(heading)


def tip_angle(catheter, q):
    """The physical tip's angle (rad) from the straight catheter's axis after settling at ``q``."""
    sample = settle(catheter, q)
    return math.acos(float(np.clip(sample.tip_pose[2, 2], -1.0, 1.0)))


def benchtop_configurations(kinematics):
    """The paper's bench bends (Sect. IV-A), at the kinematics' bend limits, towards base +x.

    ``segment 2 alone``: the distal segment at its limit; ``both in one plane``: both at theirs.
    """
    limits = kinematics.max_bend
    alone = np.zeros(kinematics.n_segments)
    alone[-1] = limits[-1]
    return {'segment 2 alone': kinematics.bend_towards(alone, 0.0),
            'both in one plane': kinematics.bend_towards(limits, 0.0)}


@dataclass
class PushRecord:
    """The worst of a stretch of direct driving (:meth:`DirectDrive.run`)."""

    surface_depth: float = 0.0   # m: the catheter's surface beyond a lumen wall, deepest
    contact_force: float = 0.0   # N: the largest single contact force
    tendon_force: float = 0.0    # N: the largest pull of any tendon
    effort: float = 0.0          # A: the largest rack current (joint_states effort, as sim_node reports it)
    recovered: int = 0           # steps recovered
    finite: bool = True          # every output finite
    fault: str = ''              # the physics stuck ('' if it never was)


class DirectDrive:
    """The racks and the stage commanded directly (no kinematics_node), as sim_node's axes follow them.

    ``rack_speed`` and ``stage_speed``: the axes' Profile Velocity (m/s), as
    sim_node's ``max_speed`` and ``insertion_max_speed``; the stage starts at
    ``start`` (m), the racks at zero.
    """

    def __init__(self, catheter, rack_speed, stage_speed, stage_limits, start=0.0):
        from catheter_sim.handle.rack_dynamics import RackSimulator
        count = catheter.robot.n_actuators
        travel = [a.travel for a in catheter.robot.actuators]
        self.catheter = catheter
        self.count = count
        self.axes = RackSimulator(count + 1, [rack_speed] * count + [stage_speed],
                                  lower=[-t for t in travel] + [stage_limits[0]],
                                  upper=list(travel) + [stage_limits[1]],
                                  max_accel=[2.0] * count + [0.1], initial=[0.0] * count + [start])
        self.sample = None

    def run(self, racks, insertion, duration, record=None):
        """Command ``racks`` (m) and ``insertion`` (m), step ``duration`` s; the PushRecord (updated)."""
        c = self.catheter
        record = record or PushRecord()
        self.axes.command(list(racks) + [insertion])
        for _ in range(max(1, int(round(duration / STEP)))):
            self.axes.step(STEP)
            sample = c.step(self.axes.position[:self.count], float(self.axes.position[-1]), STEP)
            self.sample = sample
            record.finite &= bool(np.all(np.isfinite(sample.backbone_points))
                                  and np.all(np.isfinite(sample.tip_pose)))
            if c.scene is not None:
                record.surface_depth = max(record.surface_depth, float(np.max(
                    wall_depths(c.scene, sample.backbone_points, clearance=c.properties.radius))))
            record.contact_force = max([record.contact_force] + [x.force for x in sample.contacts])
            record.tendon_force = max(record.tendon_force, float(np.max(c.engine.tendon_tensions())))
            record.effort = max(record.effort, float(np.max(c.present_current(c.rack_currents(sample.rack_forces)))))
            record.recovered += not sample.healthy and not sample.fault
            record.fault = record.fault or sample.fault
        return record

    def straighten(self, insertion):
        """Racks to zero, the stage to ``insertion``, until both are there and the shape has settled."""
        travel = abs(float(self.axes.position[-1]) - insertion)
        self.run(np.zeros(self.count), insertion, travel / float(self.axes.max_speed[-1]) + SETTLE_AFTER_STRAIGHTENING)
        return self.sample.tip_pose


SETTLE_AFTER_STRAIGHTENING = 1.5   # s after the axes arrive: the tendon targets follow at max_tendon_speed

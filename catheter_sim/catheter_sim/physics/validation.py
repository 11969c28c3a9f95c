"""The physics against the kinematics and the paper's bench: figures the tests and the bench share.

No rclpy. Each function drives a :class:`PhysicalCatheter` the way kinematics_node
would (a ramp of the racks to a configuration, then a hold) and compares.
"""

import math

import numpy as np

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

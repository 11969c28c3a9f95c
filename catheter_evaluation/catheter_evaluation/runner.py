"""One anatomy of ``make eval``: its physical catheter, the navigator's four goals, then the baseline. No rclpy.

The navigator: the Cannulator (default CannulationSettings) cannulates the
four targets in order (left renal, right renal, SMA, IMA) on one continuous
physical session, as in the demo (the catheter stays where the last goal
left it), each goal through ``offline.run_goal`` (timeout 60 s, the 1 N wall
force limit). A goal runs from its ``begin`` (backing out of the last branch
included) to its outcome; times are simulated seconds.

The physical catheter is the bundled one (config/physics.yaml) but for the
passive shaft's modelled length: in a wider aorta the iliac's ostium is
further out and the stage must stay inside the iliac, so the shaft is made
as long as the insertion limits need (``shaft_length_for``: 0.15 m, or up to
0.16 m for the widest aortas); each anatomy's shaft is in results.json.
"""

import dataclasses
import math
import time as wallclock

from catheter_navigation.cannulation import Outcome
from catheter_evaluation import anatomies
from catheter_evaluation.baseline import run_baseline
from catheter_evaluation.records import NAVIGATOR, PATH_EVERY, goal_record

GOAL_TIMEOUT = 60.0          # s per navigator goal
MAX_WALL_FORCE = 1.0         # N: the navigator's goal limit (run_goal's default)


def shaft_length_for(scene, properties, step=0.01):
    """m: the bundled shaft's length, or longer (in ``step``) as ``scene``'s highest insertion needs."""
    from catheter_sim.physics.access import AccessPath
    length = properties.shaft_length
    if not scene.access:
        return length
    deficit = scene.insertion_limits[1] - AccessPath(scene, length).highest_insertion()
    if deficit > 0.0:
        length += step * math.ceil((deficit + 1e-9) / step)
    return round(length, 6)


def physical_catheter(scene):
    """(the bundled physical catheter in ``scene`` with the shaft it needs, that shaft's length m)."""
    from catheter_kinematics.robot import default
    from catheter_sim.physics.properties import load_properties
    from catheter_sim.physics.simulation import PhysicalCatheter
    robot = default()
    properties = load_properties(robot.n_segments)
    properties = dataclasses.replace(properties, shaft_length=shaft_length_for(scene, properties))
    return PhysicalCatheter(robot, properties, scene), properties.shaft_length


def run_navigator(scene, anatomy, timeout=GOAL_TIMEOUT, physical=None):
    """The four goals on one physical session (``physical``, or a new one of ``scene``); their records."""
    from catheter_navigation.cannulation import Cannulator
    from catheter_evaluation.offline import OfflineLoop, run_goal

    class RecordingLoop(OfflineLoop):
        """OfflineLoop keeping the tip's positions."""
        def __init__(self, physical, vessel_map):
            self.steps, self.path = 0, []
            super().__init__(physical, vessel_map)

        def advance(self, bend, insertion_rate):
            super().advance(bend, insertion_rate)
            self.steps += 1
            if self.steps % PATH_EVERY == 0:
                self.path.append(self.sample.tip_pose[:3, 3].copy())

    if physical is None:
        physical, _ = physical_catheter(scene)
    loop = RecordingLoop(physical, scene)
    lines = []
    cannulator = Cannulator(loop.model, scene, log=lines.append)
    records = []
    for target in anatomies.TARGETS:
        loop.path, lines[:] = [loop.sample.tip_pose[:3, 3].copy()], []
        result = run_goal(loop, cannulator, target, timeout=timeout, max_wall_force=MAX_WALL_FORCE)
        if result.outcome is not Outcome.OUT_OF_REACH:
            loop.path.append(loop.sample.tip_pose[:3, 3].copy())
        else:
            loop.path = []
        records.append(goal_record(result, anatomy, NAVIGATOR, loop.path, lines))
    return records


def run_anatomy(task):
    """One anatomy (a pool task): (parameters, shaft length, records, wall seconds).

    The navigator's goals, then the baseline on the same physical catheter reset to its start.
    """
    seed, index, leg_limit, settle, timeout = task
    start = wallclock.perf_counter()
    params = anatomies.parameters(seed, index)
    scene = anatomies.generate(seed, index)
    physical, shaft = physical_catheter(scene)
    records = run_navigator(scene, index, timeout, physical) + run_baseline(scene, index, physical, leg_limit, settle)
    return params, shaft, records, wallclock.perf_counter() - start

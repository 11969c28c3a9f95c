"""Tip accuracy on the physical catheter: uncalibrated, calibrated and closed loop. Prints numbers; not a test.

    .venv/bin/python -m bench.bench_tip_accuracy [--quick] [--json FILE]

The handle as sim_node runs it (racks at sim_node's default speed and
acceleration, 0.2 mm of play at each pinion, the physical catheter with its
tendons' own stiffness) and a tracker at 40 Hz with 0.14 mm / 0.5 deg of
noise, driven by kinematics_node's own loop (``loop.py``), offline and in one
process, at 100 Hz: the same code as the graph, without its timing.

1. Calibration: calibrate_transmission's sweep (24 configurations, 1.2 s
   holds) through the bend mode of the uncalibrated loop, and its fit; then
   a second pass through the loop with the first pass's parameters, whose
   bend limits reach the physical catheter's whole range, fitted from them.
2. The paper's bench with the calibrated transmission: segment 2 alone and
   both segments in one plane, commanded to the bend limits: the physical
   tip's angle (paper: 35 and 72 deg).
3. Tip-velocity teleop along a 10 mm square (2 mm/s, in the tip's frame at
   the start, from a moderate bend: from its corner, and centred on it,
   measured from its first corner), then 10 s still: the path error (the
   physical tip's distance from where the command puts it: RMS, max) and
   the hold drift (how much further from the square's end the tip ever gets
   than when the motion stopped), for the uncalibrated open loop, the
   calibrated open loop and the calibrated closed loop.
4. The same, from the corner, in the aorta (the bundled scene, 60 mm up its
   left iliac), where the bend leans the tip on the wall: reported, no goal.
"""

import argparse
import math
import time

import numpy as np

from bench.bench_graph import emit_results
from catheter_common.names import FRAME_BASE, INSERTION_JOINT
from catheter_kinematics import calibration
from catheter_kinematics.kinematics_node import CONTROL_PARAMETERS, INSERTION_PARAMETERS
from catheter_kinematics.loop import build_loop
from catheter_kinematics.model import CatheterModel, quaternion_from_rotation
from catheter_kinematics.robot import default as default_robot, from_dict, to_dict
from catheter_kinematics.tip_feedback import FeedbackSettings
from catheter_navigation.vessel_map import load_scene
from catheter_sim.handle.rack_dynamics import RackSimulator
from catheter_sim.physics.properties import load_properties
from catheter_sim.physics.simulation import PhysicalCatheter
from catheter_sim.physics.tracker import Tracker

DT = 0.01                      # s: sim_node's and kinematics_node's 100 Hz
PLAY = 0.0002                  # m at each pinion (sim_node backlash)
TRACKER = dict(rate=40.0, position_noise=0.14e-3, angle_noise=math.radians(0.5))
RACK_SPEED, RACK_ACCEL = 0.05, 2.0   # sim_node's max_speed, max_acceleration
SQUARE_SIDE, SQUARE_SPEED, SETTLE, HOLD = 0.010, 0.002, 1.0, 10.0
SWEEP = dict(count=24, hold=1.2, extent=0.9, rate=0.3, seed=0)
# where the square starts: both segments bent 15 deg, segment 1 towards base +x, segment 2 towards +y
START_BENDS = np.radians([15.0, 15.0])
START_PLANES = np.radians([0.0, 45.0])


def _defaults(parameters):
    return {name: param.default for name, param in parameters.items()}


class OfflineHandle:
    """kinematics_node's loop, sim_node's racks and physical catheter, and a tracker, stepped together."""

    def __init__(self, robot_values, feedback=None, scene=None, insertion=0.0, seed=0):
        nominal = default_robot()
        self.physical = PhysicalCatheter(nominal, load_properties(nominal.n_segments), scene, 'physical')
        n = nominal.n_actuators
        has_stage = scene is not None
        travel = [a.travel for a in nominal.actuators]
        limits = list(scene.insertion_limits) if has_stage else [0.0, 0.0]
        self.axes = RackSimulator(n + has_stage, [RACK_SPEED] * n + [0.01] * has_stage,
                                  lower=[-t for t in travel] + limits[:1] * has_stage,
                                  upper=travel + limits[1:] * has_stage,
                                  max_accel=[RACK_ACCEL] * n + [0.1] * has_stage,
                                  backlash=[PLAY] * n + [0.0] * has_stage,
                                  initial=[0.0] * n + [insertion] * has_stage)
        self.physical.engine.reset(insertion)
        self.n, self.has_stage = n, has_stage
        self.model = CatheterModel(from_dict(robot_values))
        stage_parameters = {**_defaults(INSERTION_PARAMETERS),
                            'insertion_joint': INSERTION_JOINT if has_stage else '', 'insertion_limits': limits}
        self.loop = build_loop(self.model, _defaults(CONTROL_PARAMETERS), stage_parameters, feedback)
        self.tracker = Tracker(**TRACKER, seed=seed)
        self.time = 0.0
        self.rack_times, self.racks, self.pose_times, self.poses = [], [], [], []
        self.sample = None
        self._step()   # the first joint_states and tick

    def _now(self):
        return int(round(self.time * 1e9))

    def _step(self):
        now = self._now()
        self.loop.set_measured(self.axes.position, now)
        tick = self.loop.step(now)
        if tick is not None:
            self.axes.command(tick.rack_command)
            self.rack_times.append(self.time)
            self.racks.append(tick.rack_command[:self.n].copy())
        self.axes.step(DT)
        insertion = float(self.axes.position[-1]) if self.has_stage else 0.0
        self.sample = self.physical.step(self.axes.position[:self.n], insertion, DT)
        self.time += DT
        for stamp, pose in self.tracker.update(self.time, self.sample.tip_pose):
            self.pose_times.append(stamp)
            self.poses.append(pose)
            self.loop.accept_tip_pose(pose[:3, 3], quaternion_from_rotation(pose[:3, :3]), self._now())
        return self.sample

    def bend(self, rates):
        now = self._now()
        rates = np.asarray(rates, dtype=float)
        self.loop.accept_bend_velocity(rates[0::2], rates[1::2], 0.0, now, now)
        return self._step()

    def tip(self, velocity, frame=FRAME_BASE):
        now = self._now()
        self.loop.accept_tip_velocity(velocity, frame, now, now)
        return self._step()

    @property
    def commanded(self):
        return self.loop.configuration

    def move_to(self, target, rate=0.3, settle=1.0):
        """Bend mode to ``target`` (the loop's configuration), then ``settle`` s still."""
        self.bend(np.zeros(self.model.n_dof))   # the deadman press
        sweep = calibration.Sweep([target], rate, settle)
        while sweep.index == 0:
            self.bend(sweep.rates(self.commanded, self.time))


def calibrate(quick):
    """calibrate_transmission's two passes: the first through the uncalibrated loop, the second through the
    first's (its bend limits then reach the physical catheter's whole range); the second's result and both
    passes' figures."""
    values, passes = to_dict(default_robot()), []
    for seed in (SWEEP['seed'], SWEEP['seed'] + 1):
        handle = OfflineHandle(values)
        targets = calibration.sweep_targets(handle.model, 16 if quick else SWEEP['count'], SWEEP['extent'], seed)
        sweep = calibration.Sweep(targets, SWEEP['rate'], SWEEP['hold'])
        handle.bend(np.zeros(handle.model.n_dof))
        started = time.monotonic()
        while not sweep.done:
            rates = sweep.rates(handle.commanded, handle.time)
            handle.bend(rates if rates is not None else np.zeros(handle.model.n_dof))
        recorded = calibration.holds(handle.rack_times, handle.racks, handle.pose_times, handle.poses, handle.n)
        result = calibration.calibrate(from_dict(values), recorded, least_samples=10 if quick else None,
                                       fit_backlash=seed == SWEEP['seed'])
        passes.append({'holds': len(recorded.samples), 'sweep_s': handle.time, 'wall_s': time.monotonic() - started,
                       'before': _errors(result.before), 'after': _errors(result.after),
                       'transmission_gains': result.values['transmission_gains'],
                       'backlash': result.values['backlash'], 'bend_carryover': result.values['bend_carryover'],
                       'pretension_stretch': result.values['pretension_stretch']})
        values = result.values
    return result, passes


def _errors(e):
    return {'position_max_mm': e.position_max * 1e3, 'position_rms_mm': e.position_rms * 1e3,
            'heading_max_deg': math.degrees(e.heading_max), 'heading_rms_deg': math.degrees(e.heading_rms)}


def paper_bench(values):
    """The physical tip's angle (deg) with both bench configurations commanded through the bend mode."""
    out = {}
    for name, q in calibration_bench_configurations(values).items():
        handle = OfflineHandle(values)
        handle.move_to(q, settle=2.0)
        out[name] = math.degrees(math.acos(float(np.clip(handle.sample.tip_pose[2, 2], -1.0, 1.0))))
    return out


def calibration_bench_configurations(values):
    from catheter_sim.physics.validation import benchtop_configurations
    return benchtop_configurations(CatheterModel(from_dict(values)))


def square_and_hold(values, feedback, scene=None, insertion=0.0, quick=False, centred=False):
    """The square's path error, the hold's drift, and the largest wall force; mm and N.

    The path error is the physical tip's distance from where the command
    puts it at that instant (the start plus the commanded velocity
    integrated): a tip that moves too little or lags counts. The hold begins
    with the last motion command, the tip ``stop_error_mm`` from the
    square's end; ``hold_drift_mm`` is how much further from the end it ever
    gets in the HOLD s; a closed loop catching up moves the tip towards the
    end (``hold_moved_mm``); ``end_error_mm`` is where it is at the end.
    """
    handle = OfflineHandle(values, feedback, scene, insertion)
    start = np.column_stack([START_BENDS * np.cos(START_PLANES), START_BENDS * np.sin(START_PLANES)]).ravel()
    handle.move_to(start, settle=1.5)
    pose = handle.sample.tip_pose
    x, y = pose[:3, 0], pose[:3, 1]
    handle.tip(np.zeros(3))   # the deadman press of tip mode
    side_steps = int(round(SQUARE_SIDE / SQUARE_SPEED / DT))
    if centred:   # from the start, the square's centre, to its first corner
        for _ in range(side_steps // 2):
            handle.tip(-SQUARE_SPEED * (x + y))
        for _ in range(int(round(SETTLE / DT))):
            handle.tip(np.zeros(3))
    origin = handle.sample.tip_pose[:3, 3].copy()
    errors, forces, where = [], [], origin.copy()
    for direction in (x, y, -x, -y):
        for _ in range(side_steps):
            sample = handle.tip(SQUARE_SPEED * direction)
            where = where + SQUARE_SPEED * direction * DT
            errors.append(float(np.linalg.norm(sample.tip_pose[:3, 3] - where)))
            forces.append(max((c.force for c in sample.contacts), default=0.0))
    stopped = handle.sample.tip_pose[:3, 3].copy()
    stop_error = float(np.linalg.norm(stopped - where))
    drift = moved = 0.0
    for _ in range(int(round((HOLD / (2 if quick else 1)) / DT))):
        tip = handle.tip(np.zeros(3)).tip_pose[:3, 3]
        drift = max(drift, float(np.linalg.norm(tip - where)) - stop_error)
        moved = max(moved, float(np.linalg.norm(tip - stopped)))
    errors = np.array(errors)
    feedback_state = handle.loop.feedback
    return {'path_rms_mm': float(np.sqrt(np.mean(errors ** 2))) * 1e3, 'path_max_mm': float(errors.max()) * 1e3,
            'hold_drift_mm': drift * 1e3, 'hold_moved_mm': moved * 1e3, 'stop_error_mm': stop_error * 1e3,
            'end_error_mm': float(np.linalg.norm(handle.sample.tip_pose[:3, 3] - where)) * 1e3,
            'max_contact_force_n': max(forces, default=0.0),
            'loop_closed_at_end': None if feedback_state is None else feedback_state.closed}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='half the sweep and half the hold')
    parser.add_argument('--json', help='write the results to this file')
    args = parser.parse_args(argv)
    started = time.monotonic()
    results = {}
    print('calibration sweep', flush=True)
    result, results['calibration'] = calibrate(args.quick)
    for i, figures in enumerate(results['calibration']):
        print(f"  pass {i + 1}: {figures}", flush=True)
    uncalibrated, calibrated = to_dict(default_robot()), result.values
    results['paper_bench_deg'] = paper_bench(calibrated)
    print(f"  paper bench (calibrated): {results['paper_bench_deg']}", flush=True)
    closed = FeedbackSettings()
    variants = (('uncalibrated open loop', uncalibrated, None), ('calibrated open loop', calibrated, None),
                ('calibrated closed loop', calibrated, closed))
    aorta = load_scene('cranial_phantom')
    results['square'] = []
    for where, scene, insertion in (('free space', None, 0.0), ('aorta', aorta, 0.06)):
        for centred in (False, True) if scene is None else (False,):
            for name, values, feedback in variants:
                run = {'where': where, 'square': 'centred' if centred else 'from its corner', 'variant': name,
                       **square_and_hold(values, feedback, scene, insertion, args.quick, centred)}
                results['square'].append(run)
                print(f'  {run}', flush=True)
    results['wall_s'] = time.monotonic() - started
    return emit_results(results, args.json)


if __name__ == '__main__':
    raise SystemExit(main())

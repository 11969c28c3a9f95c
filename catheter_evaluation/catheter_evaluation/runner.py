"""One anatomy of ``make eval``: per access, its physical catheter, the navigator's goals, then the baseline. No rclpy.

An anatomy is a scene's data (a generated one, ``anatomies.scene_dict``, or a
lab's file, ``--scene``) and every access it allows is tried in turn: the
scene built for that access (``scene_from_dict(data, access=name)``, in that
access's catheter_base), its physical catheter, then the navigator: the
Cannulator (default CannulationSettings) cannulates the scene's targets in
order on one continuous physical session, as in the demo (the catheter stays
where the last goal left it), each goal through ``offline.run_goal`` (timeout
60 s, the 1 N wall force limit). A goal runs from its ``begin`` (backing out
of the last branch included) to its outcome; times are simulated seconds.
What cannot be run on an access (the scene or its physics refused, or the
physics failing on the way) is a goal outcome ``NOT_RUN`` per target with
the reason, not a crash. Tip paths are stored in the scene file's frame.

The physical catheter is the bundled one (config/physics.yaml) but for the
passive shaft's modelled length: in a wider aorta the iliac's ostium is
further out and the stage must stay inside the iliac, so the shaft is made
as long as the insertion limits need (``shaft_length_for``: 0.15 m, or up to
0.16 m for the widest aortas); each anatomy's shaft is in results.json.
"""

import dataclasses
import math
import time as wallclock

import numpy as np
import yaml

from catheter_navigation.cannulation import Outcome
from catheter_evaluation import anatomies
from catheter_evaluation.baseline import run_baseline
from catheter_evaluation.records import BASELINE, NAVIGATOR, PATH_EVERY, goal_record

GOAL_TIMEOUT = 60.0          # s per navigator goal
MAX_WALL_FORCE = 1.0         # N: the navigator's goal limit (run_goal's default)


def shaft_length_for(scene, properties, step=0.01):
    """m: the bundled shaft's length, or longer (in ``step``) as ``scene``'s highest insertion needs."""
    from catheter_navigation.access_path import AccessPath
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
    """The scene's targets on one physical session (``physical``, or a new one of ``scene``); their records."""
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
    for target in [b.name for b in scene.branches if b.target]:
        loop.path, lines[:] = [loop.sample.tip_pose[:3, 3].copy()], []
        result = run_goal(loop, cannulator, target, timeout=timeout, max_wall_force=MAX_WALL_FORCE)
        if result.outcome is not Outcome.OUT_OF_REACH:
            loop.path.append(loop.sample.tip_pose[:3, 3].copy())
        else:
            loop.path = []
        records.append(goal_record(result, anatomy, NAVIGATOR, loop.path, lines))
    return records


def scene_data(anatomy):
    """The scene dict of an anatomy: ``{'scene_file': path}`` or a generated one's parameters."""
    if 'scene_file' in anatomy:
        from catheter_navigation.vessel_map import scene_path
        path = scene_path(anatomy['scene_file'])
        try:
            data = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise ValueError(f'scene file {path}: {exc}') from None
        if not isinstance(data, dict):
            raise ValueError(f'scene file {path}: not a mapping')
        return data
    return anatomies.scene_dict(anatomy)


def only_targets(data, targets):
    """``data`` with only ``targets`` (names; None: all) left as targets; a ValueError names one it lacks."""
    if not targets:
        return data
    known = [b.get('name') for b in data.get('branches') or [] if isinstance(b, dict) and b.get('target', True)]
    missing = [t for t in targets if t not in known]
    if missing:
        raise ValueError(f'targets: {missing} are not targets of {data.get("name")!r} {known}')
    return dict(data, branches=[dict(b, target=b.get('name') in targets) if b.get('name') in known else b
                                for b in data['branches']])


def access_names(data):
    """The names of the accesses the scene ``data`` allows, the default first ([''] for none)."""
    from catheter_navigation.vessel_map import scene_from_dict
    return [a.name for a in scene_from_dict(data).accesses] or ['']


def not_run(targets, anatomy, method, why):
    """Records of ``targets`` that could not be run on an access: outcome NOT_RUN, ``why`` the message."""
    return [{'anatomy': int(anatomy), 'method': method, 'target': t, 'type': anatomies.BRANCH_TYPES.get(t, t),
             'outcome': 'NOT_RUN', 'success': False, 'message': why,
             'reason': 'not run: ' + ':'.join(why.split(':')[:2]),
             'time': None, 'path_length': None, 'max_wall_force': None, 'mean_wall_force': None,
             'safe_share': None, 'depth_past_ostium': None, 'heading_error_deg': None, 'attempts': 0,
             'max_penetration': None, 'path_mm': [], 'log': []} for t in targets]


def _in_file_frame(records, scene):
    frame = getattr(scene, 'to_file_frame', np.eye(4))
    for r in records:
        if r['path_mm']:
            xyz = np.asarray(r['path_mm']) @ frame[:3, :3].T + 1e3 * frame[:3, 3]
            r['path_mm'] = [[round(float(c), 1) for c in p] for p in xyz]
    return records


def run_access(data, index, access, leg_limit, settle, timeout):
    """The navigator's goals and the baseline's on one access of the scene ``data``: (shaft m, records)."""
    from catheter_navigation.vessel_map import scene_from_dict
    try:
        scene = scene_from_dict(data, access=access or None)
    except ValueError as exc:
        targets = [b['name'] for b in data.get('branches') or [] if isinstance(b, dict) and b.get('target', True)]
        return None, [dict(r, access=access) for m in (NAVIGATOR, BASELINE)
                      for r in not_run(targets, index, m, f'the scene on this access: {exc}')]
    targets = [b.name for b in scene.branches if b.target]
    try:
        physical, shaft = physical_catheter(scene)
    except Exception as exc:   # the physics cannot build this access yet: every goal says why
        why = f'the physics on this access: {type(exc).__name__}: {exc}'
        return None, [dict(r, access=access, from_above=bool(scene.access_from_above))
                      for m in (NAVIGATOR, BASELINE) for r in not_run(targets, index, m, why)]
    records = []
    for method, run in ((NAVIGATOR, lambda: run_navigator(scene, index, timeout, physical)),
                        (BASELINE, lambda: run_baseline(scene, index, physical, leg_limit, settle))):
        try:
            records += _in_file_frame(run(), scene)
        except Exception as exc:   # a physics failure on the way ends this method's goals on this access
            records += not_run(targets, index, method, f'the {method} failed: {type(exc).__name__}: {exc}')
    return shaft, [dict(r, access=access, from_above=bool(scene.access_from_above)) for r in records]


def run_anatomy(task):
    """One anatomy (a pool task): (its description, {access: shaft length}, records, wall seconds).

    ``task``: (anatomy, leg limit, settle, timeout); ``anatomy`` a generated one's {'family', 'seed',
    'index'} or {'scene_file', 'index'}. Every access the scene allows, each: the navigator's goals, then
    the baseline on the same physical catheter reset to its start.
    """
    anatomy, leg_limit, settle, timeout = task
    start = wallclock.perf_counter()
    index = anatomy['index']
    if 'scene_file' in anatomy:
        params = {k: v for k, v in anatomy.items() if k != 'targets'}
    else:
        params = anatomies.parameters(anatomy['seed'], index, anatomy.get('family', 'normal'))
    try:
        data = only_targets(scene_data(params), anatomy.get('targets'))
        accesses = access_names(data)
    except ValueError as exc:
        return params, {}, not_run([params.get('scene_file', 'scene')], index, NAVIGATOR, str(exc)), \
            wallclock.perf_counter() - start
    params = dict(params, accesses=accesses)
    shafts, records = {}, []
    for access in accesses:
        shafts[access], done = run_access(data, index, access, leg_limit, settle, timeout)
        records += done
    return params, shafts, records, wallclock.perf_counter() - start

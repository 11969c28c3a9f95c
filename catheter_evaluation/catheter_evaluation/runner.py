"""One anatomy of ``make eval``: the planning query, then per access its physical catheter and the methods. No rclpy.

An anatomy is a scene's data (a generated one, ``anatomies.scene_dict``, or a
scene file: a bundled one or a lab's, ``--scene``). First the planning query
(``approach.planning_query`` and ``recommended``: the verdict per target and
access, and the access to use), then every access it allows in turn: the
scene built for that access (``scene_from_dict(data, access=name)``, in that
access's catheter_base), its physical catheter, and on it, each session from
the catheter straight at insertion 0 (as built, or reset):

- the planner: the Cannulator (default CannulationSettings) cannulates the
  scene's targets in order on one continuous session, as in the demo (the
  catheter stays where the last goal left it), each goal through
  ``offline.run_goal`` (timeout 60 s, the 1 N wall force limit);
- a control attempt of each target the planner calls OUT_OF_REACH: the
  Cannulator with ``reach_check=False`` (every way in the stage reaches),
  twice the timeout, on a session of its own;
- the reactive entry alone (``planner=False``, the ablation): the targets on
  one session as the planner's;
- the kinematic baseline (``baseline.py``).

A goal runs from its ``begin`` (backing out of the last branch included) to
its outcome; times are simulated seconds. What cannot be run on an access
(the scene or its physics refused, or the physics failing on the way) is a
goal outcome ``NOT_RUN`` per target with the reason, not a crash. Tip paths
are stored in the scene file's frame. Every record carries the query's
verdict for its target and access (``with_verdict``).

The physical catheter is the bundled one (config/physics.yaml) but for the
passive shaft's modelled length: in a wider aorta the iliac's ostium is
further out and the stage must stay inside the iliac, so the shaft is made
as long as the insertion limits need (``shaft_length_for``: 0.15 m, or up to
0.16 m for the widest aortas); each anatomy's shaft is in results.json.
"""

import contextlib
import dataclasses
import math
import time as wallclock
from dataclasses import dataclass

import numpy as np
import yaml

from catheter_navigation.cannulation import Cannulator, CannulationSettings, Outcome
from catheter_evaluation import anatomies
from catheter_evaluation.baseline import BASELINE_LEG_LIMIT, BASELINE_SETTLE, run_baseline
from catheter_evaluation.offline import OfflineLoop, run_goal
from catheter_evaluation.records import BASELINE, CONTROL, PLANNER, REACTIVE, PATH_EVERY, goal_record

GOAL_TIMEOUT = 60.0           # s per navigator goal
CONTROL_TIMEOUT_FACTOR = 2.0  # a control attempt has twice the goal's timeout: it tries every way in
MAX_WALL_FORCE = 1.0          # N: the navigator's goal limit (run_goal's default)
# the Cannulator's settings per method: the planner ranks its ways in; the reactive entry alone (the
# ablation) keeps its fixed order; the control has no reach verdict but a covering graft's
METHOD_SETTINGS = {PLANNER: CannulationSettings(), REACTIVE: CannulationSettings(planner=False),
                   CONTROL: CannulationSettings(reach_check=False)}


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


def run_navigator(scene, anatomy, timeout=GOAL_TIMEOUT, physical=None, settings=None, method=PLANNER):
    """The scene's targets on one physical session (``physical`` as it is, or a new one of ``scene``) with the
    Cannulator of ``settings`` (default: the planner's); their records, of ``method``."""
    if physical is None:
        physical, _ = physical_catheter(scene)
    loop = RecordingLoop(physical, scene)
    lines = []
    cannulator = Cannulator(loop.model, scene, settings or METHOD_SETTINGS[PLANNER], log=lines.append)
    records = []
    for target in [b.name for b in scene.branches if b.target]:
        records.append(_goal(loop, cannulator, target, timeout, lines, anatomy, method))
    return records


def run_control(scene, anatomy, target, timeout, physical):
    """The control attempt of ``target``: the Cannulator without the reach check (every way in the stage
    reaches is tried) for ``timeout`` s, from the catheter straight at insertion 0 on ``physical`` reset."""
    physical.engine.reset(0.0)
    loop = RecordingLoop(physical, scene)
    lines = []
    cannulator = Cannulator(loop.model, scene, METHOD_SETTINGS[CONTROL], log=lines.append)
    return _goal(loop, cannulator, target, timeout, lines, anatomy, CONTROL)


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


def _goal(loop, cannulator, target, timeout, lines, anatomy, method):
    loop.path, lines[:] = [loop.sample.tip_pose[:3, 3].copy()], []
    result = run_goal(loop, cannulator, target, timeout=timeout, max_wall_force=MAX_WALL_FORCE)
    if result.outcome is not Outcome.OUT_OF_REACH:
        loop.path.append(loop.sample.tip_pose[:3, 3].copy())
    else:
        loop.path = []
    return goal_record(result, anatomy, method, loop.path, lines)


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


@dataclass(frozen=True)
class RunOptions:
    """What one anatomy runs: the goal's timeout (s; a control's is CONTROL_TIMEOUT_FACTOR times it), the
    baseline's leg limit and settle time (s), and the methods (PLANNER always; REACTIVE, CONTROL, BASELINE
    as given)."""
    timeout: float = GOAL_TIMEOUT
    leg_limit: float = BASELINE_LEG_LIMIT
    settle: float = BASELINE_SETTLE
    methods: tuple = (PLANNER, REACTIVE, CONTROL, BASELINE)


class MethodClock:
    """Wall and processor seconds per method (and the physics' building, the planning query)."""

    def __init__(self):
        self.seconds = {}

    @contextlib.contextmanager
    def timing(self, name):
        wall, cpu = wallclock.perf_counter(), wallclock.process_time()
        try:
            yield
        finally:
            spent = self.seconds.setdefault(name, [0.0, 0.0])
            spent[0] += wallclock.perf_counter() - wall
            spent[1] += wallclock.process_time() - cpu


def instant_records(scene, anatomy, methods, controls, plans):
    """The records of ``methods`` on ``scene`` when every goal of each is an OUT_OF_REACH at once (and no
    control is to run), as the Cannulator's ``begin`` and the baseline's plan give them without a step;
    None when one would move. ``plans``: {(access, target): Plan} of the planning query (the planner's
    settings), planned again where one is missing."""
    from catheter_kinematics.model import CatheterModel
    from catheter_kinematics.robot import default
    from catheter_navigation.approach import plan_approach
    from catheter_evaluation.baseline import baseline_plan
    from catheter_evaluation.offline import GoalResult
    model = CatheterModel(default())
    branches = [b for b in scene.branches if b.target]
    why = {}
    for method in methods:
        if method == BASELINE:
            waypoints, unreachable = baseline_plan(model, scene)
            if waypoints:
                return None
            why[method] = unreachable
            continue
        found = {b.name: (plans.get((scene.access, b.name)) if method == PLANNER else None)
                 or plan_approach(model, scene, b, METHOD_SETTINGS[method]) for b in branches}
        if any(plan.reachable for plan in found.values()) or (method == PLANNER and controls and found):
            return None
        why[method] = {name: plan.reason for name, plan in found.items()}
    return [goal_record(GoalResult(b.name, Outcome.OUT_OF_REACH, why[m][b.name], 0.0, 0.0, 0.0, 0.0, 1.0,
                                   math.nan, math.nan, 0, 0.0), anatomy, m) for m in methods for b in branches]


def run_access(data, index, access, options=RunOptions(), clock=None, plans=None):
    """The methods of ``options`` on one access of the scene ``data``: (shaft m, records).

    On one physical catheter: the planner's goals on one session as built; the reactive entry's on the
    same catheter reset; a control attempt of each target the planner calls out of reach, each from the
    catheter reset; the baseline, reset. An access where every goal is an OUT_OF_REACH at once (and no
    control runs) builds no physics (``instant_records``; its shaft None). ``plans``: the planning query's
    {(access, target): Plan}."""
    from catheter_navigation.vessel_map import scene_from_dict
    clock = clock or MethodClock()
    methods = [m for m in (PLANNER, REACTIVE, BASELINE) if m == PLANNER or m in options.methods]
    try:
        scene = scene_from_dict(data, access=access or None)
    except ValueError as exc:
        targets = [b['name'] for b in data.get('branches') or [] if isinstance(b, dict) and b.get('target', True)]
        return None, [dict(r, access=access) for m in methods
                      for r in not_run(targets, index, m, f'the scene on this access: {exc}')]
    where = {'access': access, 'from_above': bool(scene.access_from_above)}
    targets = [b.name for b in scene.branches if b.target]
    with clock.timing('instant verdicts'):
        instant = instant_records(scene, index, methods, CONTROL in options.methods, plans or {})
    if instant is not None:   # nothing to step on this access: its physics is not built
        return None, [dict(r, **where) for r in instant]
    try:
        with clock.timing('physics build'):
            physical, shaft = physical_catheter(scene)
    except Exception as exc:   # the physics cannot build this access: every goal says why
        why = f'the physics on this access: {type(exc).__name__}: {exc}'
        return None, [dict(r, **where) for m in methods for r in not_run(targets, index, m, why)]

    def planner():
        return run_navigator(scene, index, options.timeout, physical)

    def reactive():
        physical.engine.reset(0.0)
        return run_navigator(scene, index, options.timeout, physical, METHOD_SETTINGS[REACTIVE], REACTIVE)

    def baseline():
        return run_baseline(scene, index, physical, options.leg_limit, options.settle)

    records = []
    for method, run in ((PLANNER, planner), (REACTIVE, reactive), (BASELINE, baseline)):
        if method not in methods:
            continue
        try:
            with clock.timing(method):
                done = run()
        except Exception as exc:   # a physics failure on the way ends this method's goals on this access
            done = not_run(targets, index, method, f'the {method} failed: {type(exc).__name__}: {exc}')
        records += _in_file_frame(done, scene)
        if method == PLANNER and CONTROL in options.methods:
            for target in [r['target'] for r in done if r['outcome'] == 'OUT_OF_REACH']:
                try:
                    with clock.timing(CONTROL):
                        control = [run_control(scene, index, target, CONTROL_TIMEOUT_FACTOR * options.timeout,
                                               physical)]
                except Exception as exc:
                    control = not_run([target], index, CONTROL, f'the control failed: {type(exc).__name__}: {exc}')
                records += _in_file_frame(control, scene)
    return shaft, [dict(r, **where) for r in records]


def planning_verdicts(data, targets=None):
    """The planning query for the scene ``data`` from every access it allows: ({(access, target): Plan},
    {target: the recommended Plan}); both empty when the query cannot run on it."""
    from catheter_kinematics.model import CatheterModel
    from catheter_kinematics.robot import default
    from catheter_navigation.approach import planning_query, recommended
    try:
        plans = planning_query(CatheterModel(default()), data, METHOD_SETTINGS[PLANNER], targets)
    except ValueError:
        return {}, {}
    return {(p.access, p.target): p for p in plans}, recommended(plans)


def with_verdict(record, plans, best):
    """``record`` with the planning query's answer for its target on its access (records.goal_record)."""
    plan = plans.get((record.get('access', ''), record['target']))
    chosen = best.get(record['target'])

    recommended = chosen is not None and chosen.access == record.get('access', '')
    if plan is None:
        return dict(record, verdict=None, verdict_reason=None, way_in=None, recommended=recommended,
                    predicted_max_force=None, predicted_time=None)

    def number(x):
        return float(x) if math.isfinite(x) else None
    return dict(record, verdict='reachable' if plan.reachable else 'out_of_reach', verdict_reason=plan.reason,
                way_in=plan.way_in, recommended=recommended, predicted_max_force=number(plan.predicted_max_force),
                predicted_time=number(plan.predicted_time))


def run_anatomy(task):
    """One anatomy (a pool task): (its description, {access: shaft length}, records, wall seconds,
    {method: [wall s, processor s]}).

    ``task``: (anatomy, RunOptions); ``anatomy`` a generated one's {'family', 'seed', 'index'} or
    {'scene_file', 'index', 'family'} ('family' then the table it counts in: the bundled scenes', a lab's
    files'). The planning query first, then every access the scene allows (``run_access``).
    """
    anatomy, options = task
    start = wallclock.perf_counter()
    clock = MethodClock()
    index = anatomy['index']
    if 'scene_file' in anatomy:
        params = {k: v for k, v in anatomy.items() if k != 'targets'}
    else:
        params = anatomies.parameters(anatomy['seed'], index, anatomy.get('family', 'normal'))
    family = params.get('family', '')
    try:
        data = only_targets(scene_data(params), anatomy.get('targets'))
        accesses = access_names(data)
    except ValueError as exc:
        return params, {}, [dict(r, family=family) for r in not_run([params.get('scene_file', 'scene')], index,
                                                                      PLANNER, str(exc))], \
            wallclock.perf_counter() - start, clock.seconds
    params = dict(params, accesses=accesses)
    with clock.timing('planning query'):
        plans, best = planning_verdicts(data)
    shafts, records = {}, []
    for access in accesses:
        shafts[access], done = run_access(data, index, access, options, clock, plans)
        records += [dict(with_verdict(r, plans, best), family=family) for r in done]
    return params, shafts, records, wallclock.perf_counter() - start, clock.seconds

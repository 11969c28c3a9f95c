"""The kinematic baseline of ``make eval``: the plan without tip feedback on the offline loop. No rclpy.

On the physical catheter the navigator used, reset to its start (as built),
the kinematic plan without tip feedback (``ScriptedOperator(plan_session(...))``
stepped without a tip pose: the old kinematic operator) runs on
``offline.OfflineLoop``, as the navigator's goals do, and is scored by
TaskTracker with the lumen rule: a target is a success when the tracker
counted it. A target no kinematic pose reaches (plan_session's ValueError)
is out of reach for it. Its operator waits at the planned pose until the
target is counted: a leg that is not counted once the operator has held
there ``settle`` s (1 s: without tip feedback nothing moves any more; 1, 2,
5 and 60 s gave the same outcomes on the bundled aorta), or within
``leg_limit`` s (10 s, reduced from the navigator's 60 s timeout to fit the
time budget: see BASELINE_LEG_LIMIT), fails, and the operator is let go on
to the next.

A leg runs from the operator taking up the target (backing out of the last
one included) to the tracker counting it, or the leg limit. Times are
simulated seconds.
"""

import dataclasses
import math

from catheter_navigation.cannulation import Outcome
from catheter_navigation.goal_record import GoalRecord
from catheter_navigation.scene_choice import access_wall_name
from catheter_evaluation.records import BASELINE, PATH_EVERY, goal_record

# s per baseline leg: reduced from the navigator's 60 s to fit make eval's 15 minutes on 2 cores (with
# 60 s and a 2 s hold the defaults took 16.8 min; the baseline's successes all came within 8.2 s of
# their leg's start, and no leg was counted later, with 60 s either)
BASELINE_LEG_LIMIT = 10.0
# s: a baseline leg whose operator holds at the planned pose this long uncounted fails (without tip
# feedback nothing moves from then on: waiting out the leg limit there only costs wall time)
BASELINE_SETTLE = 1.0


def baseline_plan(model, scene):
    """(waypoints, {target: why}): plan_session on ``scene`` less the targets no kinematic pose reaches."""
    from catheter_bringup.scripted.scripted_operator import plan_session
    planning, unreachable = scene, {}
    while True:
        try:
            return plan_session(model, planning), unreachable
        except ValueError as exc:
            name = str(exc).split(':')[0]
            if name in unreachable or name not in [b.name for b in planning.branches if b.target]:
                raise
            unreachable[name] = str(exc)
            planning = dataclasses.replace(planning, branches=tuple(
                dataclasses.replace(b, target=False) if b.name == name else b for b in planning.branches))


def run_baseline(scene, anatomy, physical, leg_limit=BASELINE_LEG_LIMIT, settle=BASELINE_SETTLE):
    """The kinematic plan without tip feedback on ``physical`` (a physical catheter of ``scene``) reset to
    its start (straight at insertion 0, at rest, time 0: as built, without building its walls again);
    the records of the scene's targets."""
    from catheter_navigation.lumen import branch_coordinates, heading_error
    from catheter_evaluation.offline import GoalResult, OfflineLoop
    from catheter_bringup.scoring.tasks import TaskTracker
    from catheter_bringup.scripted.scripted_operator import Phase, ScriptedOperator

    physical.engine.reset(0.0)
    loop = OfflineLoop(physical, scene)
    waypoints, unreachable = baseline_plan(loop.model, scene)
    operator = ScriptedOperator(waypoints)
    tracker = TaskTracker(scene)
    branches = {b.name: b for b in scene.branches}
    legs = {}              # target -> {'record', 'penetration', 'path', 'start', 'end', 'pose'}
    let_go = set()         # targets whose leg limit passed: the operator is told they were reached
    steps, current = 0, None
    # each sample is scored before the operator's rates for it step the loop (as run_goal does)
    while operator.phase is not Phase.DONE:
        now, sample = loop.time, loop.sample
        target = operator.current.target
        if target != current:
            if current is not None:
                legs[current]['end'] = now
            legs[target] = {'record': GoalRecord(now), 'penetration': 0.0, 'path': [], 'start': now,
                            'holding_since': None}
            current = target
        leg = legs[target]
        pose, backbone = sample.tip_pose, sample.backbone_points
        force = loop.wall_force()
        penetration = max((c.penetration for c in sample.contacts), default=0.0)
        leg['record'].add_tip(pose[:3, 3])
        leg['record'].add_force(force)
        leg['penetration'] = max(leg['penetration'], max((c.penetration for c in sample.contacts
                                                          if c.wall != access_wall_name(scene)), default=0.0))
        if steps % PATH_EVERY == 0:
            leg['path'].append(pose[:3, 3].copy())
        tracker.record_contact(force, penetration)
        tracker.update(now, pose[:3, 3], pose[:3, 2], backbone, penetration)
        if operator.phase is Phase.DWELL and leg['holding_since'] is None:
            leg['holding_since'] = now
        holding = now - leg['holding_since'] if leg['holding_since'] is not None else 0.0
        if target not in tracker.reached and target not in let_go \
                and (now - leg['start'] > leg_limit or holding > settle):
            let_go.add(target)
            leg['pose'] = pose.copy()
            leg['why'] = (f'held {holding:.0f} s at the planned pose' if leg['holding_since'] is not None
                          else f'not at the planned pose in {leg_limit:.0f} s') \
                + ', ' + _why_not_counted(scene, branches[target], pose, backbone, penetration)
        if target in tracker.reached and 'pose' not in leg:
            leg['pose'] = pose.copy()
        loop.advance(*operator.step(now, loop.q, loop.insertion, set(tracker.reached) | let_go))
        steps += 1
    if current is not None:
        legs[current]['end'] = loop.time
    records = []
    for target in [b.name for b in scene.branches if b.target]:
        if target in unreachable:
            result = GoalResult(target, Outcome.OUT_OF_REACH, unreachable[target], 0.0, 0.0, 0.0, 0.0, 1.0,
                                float('nan'), float('nan'), 0, 0.0)
            records.append(goal_record(result, anatomy, BASELINE))
            continue
        leg = legs[target]
        record, branch = leg['record'], branches[target]
        pose = leg.get('pose', loop.sample.tip_pose)
        s, _ = branch_coordinates(branch, pose[:3, 3])
        if target in tracker.reached:
            outcome, message = Outcome.NONE, ''
            elapsed = max(0.0, tracker.reached[target] - leg['start'])
            max_force, _ = tracker.wall_maxima(target)
        else:
            outcome = Outcome.TIMEOUT
            message = f'{target}: not counted by the tracker: {leg.get("why", "the session ended")}'
            elapsed = leg['end'] - leg['start']
            max_force = record.max_force
        result = GoalResult(target, outcome, message, elapsed, record.path_length, max_force, record.mean_force,
                            record.safe_share, s - branch.ostium, heading_error(pose[:3, 2], branch.direction),
                            1, leg['penetration'])
        records.append(goal_record(result, anatomy, BASELINE, leg['path']))
    return records


def _why_not_counted(scene, branch, pose, backbone, penetration):
    """Why TaskTracker does not count ``branch`` with the tip at ``pose``: which of its rules fails."""
    from catheter_navigation.lumen import branch_coordinates, branch_entered, heading_error
    from catheter_bringup.scoring.tasks import WALL_TOLERANCE, backbone_wall_depth
    tip, heading = pose[:3, 3], pose[:3, 2]
    if branch_entered(branch, tip, heading, scene.heading_tolerance):
        depth = backbone_wall_depth(scene, backbone)
        if depth > WALL_TOLERANCE:
            return f'tip in, the lumen rule fails (backbone {depth * 1e3:.1f} mm into a wall)'
        return f'tip in, the lumen rule fails (contact {penetration * 1e3:.1f} mm into a wall)'
    s, radial = branch_coordinates(branch, tip)
    if branch.ostium <= s <= branch.ostium + branch.length and radial <= branch.radius:
        return (f'tip in the lumen, heading {math.degrees(heading_error(heading, branch.direction)):.0f} deg '
                f'off (tolerance {math.degrees(scene.heading_tolerance):.0f})')
    return f'tip not in the branch ({(s - branch.ostium) * 1e3:.0f} mm past the ostium, {radial * 1e3:.1f} mm off axis)'

"""Made-up goal records for the evaluation's pure tests: three anatomies on one access, no physics."""

import numpy as np

from catheter_navigation.cannulation import Outcome
from catheter_evaluation import anatomies
from catheter_evaluation.offline import GoalResult
from catheter_evaluation.records import BASELINE, CONTROL, PLANNER, REACTIVE, goal_record

ANATOMIES = 3
FAMILY, ACCESS = 'normal', 'left_iliac'
TURN = ('right_renal is out of reach: its turn from the access 95 deg is more than the bends can turn (74 deg '
        'with both at their limits)')


def result(target, outcome, message='', time=10.0, force=0.3, path_length=0.1):
    return GoalResult(target, outcome, message, time, path_length, force, 0.05, 1.0, 0.01, 0.1, 1, 0.0)


def placed(record, verdict='reachable', recommended=True, predicted_force=None, predicted_time=None,
           family=FAMILY, access=ACCESS):
    """``record`` where the runner puts it (family, access) with the planning query's answer for it."""
    return dict(record, family=family, access=access, from_above=False, verdict=verdict, recommended=recommended,
                predicted_max_force=predicted_force, predicted_time=predicted_time)


def records():
    """Per anatomy, the planner enters the left renal (in 10 s at 0.3 N; predicted 0.6 N and 15 s), calls the
    right renal out of reach, gives up on the SMA after a logged failed attempt, and ends the IMA at its
    first sample on the force it inherited. The right renal's control enters it in anatomy 0 (a false
    OUT_OF_REACH) and times out in the others (true ones). The reactive entry enters the left renal (20 s,
    0.7 N) and nothing else; the baseline enters the left renal, the SMA and the IMA but in anatomy 0, where
    it times out on each, and no kinematic pose enters the right renal."""
    made_up = []
    for anatomy in range(ANATOMIES):
        made_up += [
            placed(goal_record(result('left_renal', Outcome.NONE), anatomy, PLANNER,
                               path=[np.zeros(3), np.ones(3) * 0.01]), predicted_force=0.6, predicted_time=15.0),
            placed(goal_record(result('right_renal', Outcome.OUT_OF_REACH, TURN, 0.0, 0.0), anatomy, PLANNER),
                   verdict='out_of_reach'),
            placed(goal_record(result('superior_mesenteric', Outcome.GAVE_UP,
                                      'superior_mesenteric: given up after 3 attempts: the tip did not drop '
                                      'into the ostium in 60 mm of advance'), anatomy, PLANNER,
                               log=['superior_mesenteric: attempt 3 failed: the tip did not drop into the '
                                    'ostium in 60 mm of advance (tip 20 mm along the branch from the ostium)'])),
            placed(goal_record(result('inferior_mesenteric', Outcome.WALL_FORCE_EXCEEDED,
                                      '1.50 N on a wall (limit 1.0 N)', 0.0, 1.5), anatomy, PLANNER)),
            placed(goal_record(result('right_renal', Outcome.NONE if anatomy == 0 else Outcome.TIMEOUT,
                                      '' if anatomy == 0 else 'not in right_renal after 120 s',
                                      30.0 if anatomy == 0 else 120.0, 0.8), anatomy, CONTROL),
                   verdict='out_of_reach'),
        ]
        made_up += [placed(goal_record(result(t, Outcome.NONE, time=20.0, force=0.7) if t == 'left_renal' else
                                       result(t, Outcome.OUT_OF_REACH, TURN.replace('right_renal', t), 0.0, 0.0)
                                       if t == 'right_renal' else
                                       result(t, Outcome.GAVE_UP, f'{t}: given up after 3 attempts: the tip did '
                                              'not drop into the ostium'), anatomy, REACTIVE),
                           verdict='out_of_reach' if t == 'right_renal' else 'reachable')
                    for t in anatomies.TARGETS]
        for t in anatomies.TARGETS:
            if t == 'right_renal':
                done = result(t, Outcome.OUT_OF_REACH, f'{t}: no pose within the bend and insertion limits enters '
                              'it', 0.0, 0.0)
            elif anatomy:
                done = result(t, Outcome.NONE, time=20.0)
            else:
                done = result(t, Outcome.TIMEOUT, f'{t}: not counted by the tracker: held 5 s at the planned pose, '
                              'tip not in the branch (-3 mm past the ostium, 4.0 mm off axis)', 20.0)
            made_up.append(placed(goal_record(done, anatomy, BASELINE),
                                  verdict='out_of_reach' if t == 'right_renal' else 'reachable'))
    return made_up

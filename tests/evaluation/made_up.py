"""Made-up goal records for the evaluation's pure tests: three anatomies, no physics."""

import numpy as np

from catheter_navigation.cannulation import Outcome
from catheter_evaluation import anatomies
from catheter_evaluation.offline import GoalResult
from catheter_evaluation.records import BASELINE, NAVIGATOR, goal_record

ANATOMIES = 3


def result(target, outcome, message='', time=10.0, force=0.3, path_length=0.1):
    return GoalResult(target, outcome, message, time, path_length, force, 0.05, 1.0, 0.01, 0.1, 1, 0.0)


def records():
    """Per anatomy: the navigator enters the left renal, the right renal is out of reach, the SMA gives
    up after a logged failed attempt, the IMA ends at its first sample on the force it inherited; the
    baseline enters all four but in anatomy 0, where it times out on every one."""
    made_up = []
    for anatomy in range(ANATOMIES):
        made_up += [
            goal_record(result('left_renal', Outcome.NONE), anatomy, NAVIGATOR,
                        path=[np.zeros(3), np.ones(3) * 0.01]),
            goal_record(result('right_renal', Outcome.OUT_OF_REACH,
                               'right_renal is out of reach: its turn from the access 95 deg is more than the '
                               'bends can turn (74 deg with both at their limits)', 0.0, 0.0),
                        anatomy, NAVIGATOR),
            goal_record(result('superior_mesenteric', Outcome.GAVE_UP,
                               'superior_mesenteric: given up after 3 attempts: the tip did not drop '
                               'into the ostium in 60 mm of advance'), anatomy, NAVIGATOR,
                        log=['superior_mesenteric: attempt 3 failed: the tip did not drop into the '
                             'ostium in 60 mm of advance (tip 20 mm along the branch from the ostium)']),
            goal_record(result('inferior_mesenteric', Outcome.WALL_FORCE_EXCEEDED,
                               '1.50 N on a wall (limit 1.0 N)', 0.0, 1.5), anatomy, NAVIGATOR),
        ]
        made_up += [goal_record(result(t, Outcome.NONE if anatomy else Outcome.TIMEOUT,
                                       '' if anatomy else f'{t}: not counted by the tracker: held 5 s at '
                                       'the planned pose, tip not in the branch (-3 mm past the ostium, '
                                       '4.0 mm off axis)', 20.0), anatomy, BASELINE)
                    for t in anatomies.TARGETS]
    return made_up

"""One goal's record, as results.json holds it, and the short reason of a goal that did not succeed. No rclpy."""

import math
import re

from catheter_navigation.cannulation import Outcome
from catheter_evaluation import anatomies

# the methods: the navigator with its planner, the reactive entry alone (the ablation), the control attempt of
# a target the planner calls out of reach, and the kinematic plan without tip feedback
PLANNER, REACTIVE, CONTROL, BASELINE = 'planner', 'reactive', 'control', 'baseline'
COLUMNS = (PLANNER, REACTIVE, BASELINE)      # the methods a table compares (the controls count in the planner's)
PATH_EVERY = 10              # samples (0.1 s) between the stored tip path's points


def goal_record(result, anatomy, method, path=(), log=()):
    """The JSON-able record of one goal: an offline.GoalResult-like ``result`` (outcome an Outcome).

    The runner adds where it ran (``family``, ``access``, ``from_above``) and the planning query's answer
    for its target on that access (``verdict``: 'reachable' or 'out_of_reach', None where the query
    could not run; ``recommended``: this access is the one the query recommends for the target;
    ``predicted_max_force`` N, ``predicted_time`` s: the plan's first way in)."""
    def number(x):
        return None if x is None or not math.isfinite(x) else float(x)
    return {'anatomy': int(anatomy), 'method': method, 'target': result.target,
            'type': anatomies.BRANCH_TYPES.get(result.target, result.target),
            'outcome': Outcome(result.outcome).name, 'success': Outcome(result.outcome) is Outcome.NONE,
            'message': result.message, 'reason': reason_kind(Outcome(result.outcome), result.message, result.time),
            'time': number(result.time), 'path_length': number(result.path_length),
            'max_wall_force': number(result.max_wall_force), 'mean_wall_force': number(result.mean_wall_force),
            'safe_share': number(result.safe_share), 'depth_past_ostium': number(result.depth_past_ostium),
            'heading_error_deg': number(math.degrees(result.heading_error)
                                        if math.isfinite(result.heading_error) else float('nan')),
            'attempts': int(result.attempts), 'max_penetration': number(result.max_penetration),
            'path_mm': [[round(1e3 * float(c), 1) for c in p] for p in path], 'log': list(log)}


# Why a goal did not succeed, from its message: (substring, short reason), the first that matches.
_REASONS = (
    ('no pose within the bend and insertion limits', 'no kinematic pose enters it'),   # may say its turn too
    ('more than the bends', 'turn beyond the bends'),   # the navigator's words: "more than the bends' 74 deg"
    ('behind the graft', 'covered by a graft'),
    ("stage's travel ends", 'ostium beyond the stage'),
    ('no way in starts within', 'no start within the stage'),
    ('did not drop into the ostium', 'tip did not drop into the ostium'),
    ('fell out of the ostium', 'tip fell out while turning'),
    ('the tip left the branch', 'tip left the branch advancing'),
    ('short of the goal', 'in, but short of the entry rule'),
    ('into a wall', 'tip went into a wall'),
    (' N on a wall', 'wall force limit'),
    ('not at the planned pose', 'leg limit before the planned pose'),
    ('the lumen rule fails (backbone', 'tip in, backbone in a wall'),
    ('the lumen rule fails (contact', 'tip in, contact in a wall'),
    ('deg off (tolerance', 'tip in, heading off'),
    ('tip not in the branch', 'tip not in the branch'),
    ('not in ', 'timeout'),
)


def reason_kind(outcome, message, time=None):
    """A short reason for a goal's outcome ('' for a success); ``time``: s the goal ran."""
    if outcome is Outcome.NONE:
        return ''
    if outcome is Outcome.WALL_FORCE_EXCEEDED and time is not None and time < 0.05:
        return 'force > limit at the start (left by the last goal)'
    phase = re.search(r' N on a wall in (\w+)', message)
    if outcome is Outcome.WALL_FORCE_EXCEEDED and phase:
        return f'wall force limit in {phase.group(1)}'
    for key, short in _REASONS:
        if key in message:
            return short
    return outcome.name.lower()

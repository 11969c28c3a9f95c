"""Which access the demo takes each target from, and the session per access; no rclpy.

On a scene that allows more than one access (the aneurysm scenes: the groin
and from above) the demo asks the navigator's planner
(``catheter_navigation.approach``) offline, before anything starts, which
access it recommends per target, then runs the graph once per access with
only that access's targets (:func:`sessions_by_access`); a target no access
reaches is not run, its reason printed. The session's targets reach
task_node and the scripted clinician as their ``targets`` parameter
(:func:`target_names`, :func:`only_targets`).
"""

import dataclasses
from dataclasses import dataclass

RECOMMENDED = 'recommended'   # the demo's --access default: each target from the planner's access
OUT_OF_REACH_PREFIX = ' is out of reach: '   # a Plan's reason: '<target> is out of reach: why'


def target_names(text):
    """The names of a ``targets`` parameter: comma-separated, blanks around each ignored; '' is none
    (every target). A ValueError names ``targets`` for an empty or repeated name."""
    if not text.strip():
        return ()
    names = tuple(name.strip() for name in text.split(','))
    if not all(names):
        raise ValueError(f'targets: {text!r} has an empty name (expected names separated by commas)')
    if len(set(names)) != len(names):
        raise ValueError(f'targets: {text!r} names a target twice')
    return names


def only_targets(scene, names):
    """``scene`` with only the target branches ``names`` left as targets (the others stay in the map, as
    context: walls, markers); ``names`` empty: ``scene`` itself. The rings are a course threaded in order:
    they stay. A ValueError names ``targets`` for a name that is no target branch of the scene."""
    if not names:
        return scene
    known = [b.name for b in scene.branches if b.target]
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ValueError(f'targets: {unknown} are not target branches of the scene {scene.name} {known}')
    branches = tuple(dataclasses.replace(b, target=b.name in names) if b.target else b for b in scene.branches)
    return dataclasses.replace(scene, branches=branches)


@dataclass(frozen=True)
class AccessSession:
    """One run of the graph: the access and the targets the planner recommends it for, in the scene's
    order."""
    access: str
    from_above: bool
    targets: tuple


def sessions_by_access(best, accesses):
    """(sessions, out_of_reach) from the planner's pick per target (``best``: {target: Plan}, as
    ``approach.recommended`` gives it, in the scene's target order): a session per access that some
    target is recommended from, in the order of ``accesses`` (the scene's access names), and
    {target: why} for the targets no access reaches."""
    sessions, out_of_reach = [], {}
    for target, plan in best.items():
        if not plan.reachable:
            out_of_reach[target] = plan.reason.split(OUT_OF_REACH_PREFIX, 1)[-1]
    order = list(accesses) + sorted({p.access for p in best.values()} - set(accesses))
    for access in order:
        plans = [p for p in best.values() if p.reachable and p.access == access]
        if plans:
            sessions.append(AccessSession(access, plans[0].from_above, tuple(p.target for p in plans)))
    return sessions, out_of_reach


def plan_line(target, plan):
    """The planner's word on one target, as the demo prints it before it starts."""
    if not plan.reachable:
        return f'{target}: out of reach from every access: {plan.reason.split(OUT_OF_REACH_PREFIX, 1)[-1]}'
    return (f'{target}: {plan.way_in}; predicted {plan.predicted_max_force:.2f} N, '
            f'{plan.predicted_time:.1f} s')


def largest_session(sessions):
    """The session with the most targets (the first of equals), or None: the one access a person
    steering takes on a scene with several."""
    return max(sessions, key=lambda s: len(s.targets), default=None)


def demo_exit_code(sessions, reached, out_of_reach):
    """0 when every target of every session was reached (``reached``: the names) and no target is out of
    reach from every access (``out_of_reach``); else 1."""
    wanted = {target for session in sessions for target in session.targets}
    return 0 if wanted <= set(reached) and not out_of_reach else 1

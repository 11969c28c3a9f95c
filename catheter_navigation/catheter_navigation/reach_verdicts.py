"""The planning query's answer as rows: a verdict per target per access, the recommended access marked.
No rclpy.

navigator_node's ``plan_cannulation`` service answers with these rows
(catheter_msgs/msg/ReachVerdict, field for field). The plans are the
planner's (:func:`catheter_navigation.approach.planning_query`, which
:func:`planned_rows` runs once for every target of the map, anywhere: the
node runs it in a process of its own), and :class:`ReachQuery` keeps them,
so a call only picks rows; :func:`verdict_rows` turns plans into rows, the
recommendation :func:`catheter_navigation.approach.recommended`'s.
"""

import math
import time
from dataclasses import dataclass

from catheter_navigation.approach import planning_query, recommended


@dataclass(frozen=True)
class VerdictRow:
    """One target from one access: the fields of catheter_msgs/msg/ReachVerdict."""
    target: str
    access: str
    from_above: bool
    reachable: bool
    way_in: str                 # words; '' when out of reach
    reason: str                 # '<target> is out of reach: ...'; '' when reachable
    predicted_max_force: float  # N (NaN when out of reach)
    predicted_time: float       # s (NaN when out of reach)
    recommended: bool           # the access the planner recommends for this target


def verdict_rows(plans):
    """A VerdictRow per Plan of ``plans`` (approach.Plan), in their order; per target exactly one row is
    ``recommended`` (of a target out of reach from every access, the one whose reason the planner gives)."""
    best = recommended(plans)
    return [VerdictRow(plan.target, plan.access, bool(plan.from_above), plan.reachable, plan.way_in,
                       '' if plan.reachable else plan.reason,
                       float(plan.predicted_max_force) if plan.reachable else math.nan,
                       float(plan.predicted_time) if plan.reachable else math.nan,
                       best.get(plan.target) is plan)
            for plan in plans]


def unknown_targets(requested, targets):
    """The names of ``requested`` that are not among ``targets``, in the request's order, once each."""
    known = set(targets)
    return list(dict.fromkeys(name for name in requested if name not in known))


def planned_rows(model, scene_file, settings):
    """(rows, error, seconds): every VerdictRow of the map ``scene_file`` (a bundled name, a path or a scene
    dict) for the CatheterModel ``model`` and the CannulationSettings ``settings``, or None and why the
    planner failed, and the time it took (s). Plain data: it may run in another process."""
    start = time.monotonic()
    try:
        return tuple(verdict_rows(planning_query(model, scene_file, settings))), None, time.monotonic() - start
    except Exception as exc:  # noqa: BLE001 (a call must get an answer, whatever went wrong)
        return None, f'the planner failed: {type(exc).__name__}: {exc}', time.monotonic() - start


@dataclass(frozen=True)
class Answer:
    """What a call answers: the rows asked for, or why none."""
    success: bool
    message: str
    rows: tuple = ()


class ReachQuery:
    """The planning query of one map, computed once and answered from then on.

    ``model``: the CatheterModel; ``scene_file``: the map (a bundled name, a path or a scene dict, as
    ``planning_query`` takes it); ``settings``: the navigator's CannulationSettings; ``targets``: the
    map's target branches, in its order. :meth:`compute` plans here; :meth:`take` keeps what
    :func:`planned_rows` gave elsewhere.
    """

    def __init__(self, model, scene_file, settings, targets):
        self.model, self.scene_file, self.settings = model, scene_file, settings
        self.targets = list(targets)
        self.rows = None        # every VerdictRow, once computed
        self.error = None       # why the planner failed, in words
        self.seconds = None     # s the computation took

    @property
    def done(self):
        return self.rows is not None or self.error is not None

    def compute(self):
        """Plan every target from every access, here."""
        self.take(planned_rows(self.model, self.scene_file, self.settings))

    def take(self, planned):
        """Keep ``planned``, :func:`planned_rows`' (rows, error, seconds)."""
        rows, error, self.seconds = planned
        self.rows, self.error = (rows, None) if error is None else (None, error)

    def check(self, requested):
        """An Answer of failure when ``requested`` names a target the map does not have, else None."""
        unknown = unknown_targets(requested, self.targets)
        if not unknown:
            return None
        names = ', '.join(repr(name) for name in unknown)
        return Answer(False, f'unknown target{"s" if len(unknown) > 1 else ""} {names}: the map\'s targets are '
                             f'{self.targets}')

    def answer(self, requested):
        """The Answer to a call for the targets ``requested`` (empty: all), once computed."""
        refused = self.check(requested)
        if refused is not None:
            return refused
        if self.error is not None:
            return Answer(False, self.error)
        wanted = set(requested or self.targets)
        rows = tuple(row for row in self.rows if row.target in wanted)
        accesses = list(dict.fromkeys(row.access for row in rows))
        reachable = sum(row.reachable for row in rows)
        return Answer(True, f'{len(wanted)} target{"s" if len(wanted) != 1 else ""} from {len(accesses)} '
                            f'access{"es" if len(accesses) != 1 else ""} {accesses}: {reachable} of {len(rows)} '
                            'in reach', rows)

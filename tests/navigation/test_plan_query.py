"""The planning query: the planner's plans as verdict rows (no ROS), and navigator_node's
``plan_cannulation`` service, the real entry point as a process, on the aneurysm map ``aaa`` (two
accesses: the left iliac from the groin, the aorta from above): every verdict, the executor free while it
plans, nothing moved, and its planning process stopped with it."""

import math
import time

from catheter_msgs.srv import PlanCannulation
from catheter_msgs.msg import BendVelocity
from catheter_common.qos import COMMAND_QOS
from catheter_navigation.approach import Attempt, Plan, Prediction, Strategy
from catheter_navigation.reach_verdicts import ReachQuery, VerdictRow, unknown_targets, verdict_rows
from catheter_navigation.vessel_map import load_scene

PLANNED_WITHIN = 90.0   # s for the first call (about 5 s on aaa alone; the suite runs two at a time)
ANSWERED_WITHIN = 5.0   # s for a call the node answers without planning (ms; 0.16 s at a load of 7)


def _plan(target, access, from_above, force=None, time_s=None, enters=True, reason=''):
    """A Plan as the planner gives it: with one way in (``force`` N, ``time_s`` s), or none (``reason``)."""
    if force is None:
        return Plan(target, access, from_above, reason=f'{target} is out of reach: {reason}')
    attempt = Attempt(Strategy.FROM_ABOVE if from_above else Strategy.SLIDE_UP, 0.07, math.radians(5.0))
    return Plan(target, access, from_above, (attempt,), (Prediction(enters, 0.0, force / 60.0, time_s),), '',
                force, time_s)


def test_the_rows_are_the_plans_with_one_recommended_access_per_target():
    plans = [_plan('left_renal', 'left_iliac', False, reason='its turn from the left_iliac access is 113 deg'),
             _plan('left_renal', 'aorta', True, force=0.07, time_s=15.6),
             _plan('celiac_trunk', 'left_iliac', False, force=0.9, time_s=20.0),
             _plan('celiac_trunk', 'aorta', True, force=0.4, time_s=12.8),
             _plan('right_renal', 'left_iliac', False, reason='the turn'),
             _plan('right_renal', 'aorta', True, reason='no way in starts within the stage\'s travel')]
    rows = verdict_rows(plans)
    assert [(r.target, r.access) for r in rows] == [(p.target, p.access) for p in plans]
    groin = rows[0]
    assert not groin.reachable and groin.way_in == '' and not groin.recommended and not groin.from_above
    assert groin.reason == 'left_renal is out of reach: its turn from the left_iliac access is 113 deg'
    assert math.isnan(groin.predicted_max_force) and math.isnan(groin.predicted_time)
    above = rows[1]
    assert above == VerdictRow('left_renal', 'aorta', True, True,
                                'from above (the aorta access), pulled back along the wall onto the ostium from past it', '',
                               0.07, 15.6, True)
    assert [r.recommended for r in rows[2:4]] == [False, True]   # the least predicted force
    assert [r.recommended for r in rows[4:]] == [True, False]    # out of reach from both: the first's reason
    for target in {r.target for r in rows}:
        assert sum(r.recommended for r in rows if r.target == target) == 1


def test_an_unknown_target_is_named_and_answered_without_planning():
    query = ReachQuery(None, 'no such file', None, ['left_renal', 'right_renal'])
    assert unknown_targets(['heart', 'left_renal', 'heart', 'liver'], query.targets) == ['heart', 'liver']
    answer = query.check(['heart', 'left_renal'])
    assert not answer.success and answer.rows == ()
    assert "'heart'" in answer.message and 'left_renal' in answer.message
    assert query.check([]) is None and query.check(['right_renal']) is None
    assert not query.done   # nothing was planned for it


def test_a_planner_that_fails_answers_every_call_with_why():
    query = ReachQuery(None, 'scene_that_does_not_exist.yaml', None, ['left_renal'])
    query.compute()
    assert query.done and query.rows is None and query.seconds >= 0.0
    answer = query.answer([])
    assert not answer.success and answer.message.startswith('the planner failed: ')


def test_the_answer_picks_the_targets_asked_for_in_the_maps_order():
    query = ReachQuery(None, None, None, ['left_renal', 'celiac_trunk'])
    query.rows = tuple(verdict_rows([_plan('left_renal', 'left_iliac', False, reason='the turn'),
                                     _plan('left_renal', 'aorta', True, force=0.1, time_s=10.0),
                                     _plan('celiac_trunk', 'left_iliac', False, reason='the turn'),
                                     _plan('celiac_trunk', 'aorta', True, force=0.4, time_s=12.0)]))
    every = query.answer([])
    assert every.success and len(every.rows) == 4
    assert every.message == "2 targets from 2 accesses ['left_iliac', 'aorta']: 2 of 4 in reach"
    one = query.answer(['celiac_trunk'])
    assert [(r.target, r.access) for r in one.rows] == [('celiac_trunk', 'left_iliac'), ('celiac_trunk', 'aorta')]


# -- navigator_node's service ------------------------------------------------------------------

def _comparable(verdict):
    """A ReachVerdict's fields, NaN as None (NaN equals nothing, itself included)."""
    return tuple(None if isinstance(value, float) and math.isnan(value) else value
                 for value in (getattr(verdict, name) for name in verdict.get_fields_and_field_types()))


class PlanUser:
    """The test's client of ``plan_cannulation``, every wait bounded."""

    def __init__(self, probe):
        self.probe = probe
        self.client = probe.client(PlanCannulation, 'plan_cannulation')
        probe.wait_until(self.client.service_is_ready, 30.0, 'the plan_cannulation service')

    def send(self, targets=()):
        return self.client.call_async(PlanCannulation.Request(targets=list(targets))), time.monotonic()

    def answer(self, sent, timeout):
        """(the response, s it took)."""
        future, start = sent
        self.probe.wait_until(future.done, timeout, 'the answer of plan_cannulation')
        return future.result(), time.monotonic() - start

    def call(self, targets=(), timeout=ANSWERED_WITHIN):
        return self.answer(self.send(targets), timeout)


def test_the_navigator_answers_the_planning_query_on_aaa_and_moves_nothing(graph, probe):
    graph.start('navigator_node', params={'scene': 'aaa'})
    commands = [probe.collect(topic, BendVelocity, COMMAND_QOS) for topic in ('bend_velocity',
                                                                               'navigation/bend_velocity')]
    user = PlanUser(probe)
    first = user.send()
    # while the plans are computed the node answers: the executor is not blocked
    unknown, unknown_took = user.call(['heart'])
    assert not unknown.success and "'heart'" in unknown.message and not unknown.verdicts
    response, planned_took = user.answer(first, PLANNED_WITHIN)
    assert response.success, response.message

    scene = load_scene('aaa')
    targets = [b.name for b in scene.branches if b.target]
    accesses = [a.name for a in scene.accesses]
    assert accesses == ['left_iliac', 'aorta']
    verdicts = {(v.target, v.access): v for v in response.verdicts}
    assert len(response.verdicts) == len(verdicts) == len(targets) * len(accesses)
    assert set(verdicts) == {(t, a) for t in targets for a in accesses}
    assert [v.target for v in response.verdicts] == [t for t in targets for _ in accesses]
    for target in targets:
        groin, above = verdicts[target, 'left_iliac'], verdicts[target, 'aorta']
        assert not groin.from_above and above.from_above
        # the aneurysm's branches run caudally, as in patients: from the groin a turn beyond the bends
        assert not groin.reachable and not groin.way_in, groin
        assert groin.reason.startswith(f'{target} is out of reach: ') and 'turn' in groin.reason, groin.reason
        assert math.isnan(groin.predicted_max_force) and math.isnan(groin.predicted_time)
        assert above.reachable and above.reason == '' and 'from above' in above.way_in, above
        assert above.predicted_max_force >= 0.0 and above.predicted_time > 0.0
        assert [groin.recommended, above.recommended] == [False, True]

    again, cached_took = user.call()
    assert [_comparable(v) for v in again.verdicts] == [_comparable(v) for v in response.verdicts]
    one, _ = user.call(['celiac_trunk'])
    assert one.success and [v.access for v in one.verdicts] == accesses
    print(f'plan_cannulation on aaa: first call {planned_took:.2f} s (the planning), an unknown target while '
          f'it planned {unknown_took * 1e3:.0f} ms, a call after it {cached_took * 1e3:.0f} ms')
    probe.spin_for(0.2)
    assert [len(c.messages) for c in commands] == [0, 0]   # it moved nothing
    graph.check_alive()


def _children(pid):
    """The pids of the processes ``pid`` started (Linux: /proc/<pid>/task/*/children)."""
    from pathlib import Path
    children = set()
    for task in Path(f'/proc/{pid}/task').glob('*'):
        try:
            children.update(int(child) for child in (task / 'children').read_text().split())
        except FileNotFoundError:   # a thread that ended meanwhile
            pass
    return children


def _running(pid):
    """Whether ``pid`` runs (a zombie, or a pid gone, does not)."""
    from pathlib import Path
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0] not in 'ZX'
    except (FileNotFoundError, IndexError):
        return False


def test_a_navigator_stopped_while_it_plans_stops_its_planning_process_too(graph, probe):
    navigator = graph.start('navigator_node', params={'scene': 'aaa'})
    user = PlanUser(probe)
    user.send()
    planning = probe.wait_until(lambda: _children(navigator.pid), 25.0, 'the planning process')
    assert all(_running(pid) for pid in planning)
    assert graph.stop(navigator) == 0
    probe.wait_until(lambda: not any(_running(pid) for pid in planning), 5.0, 'the planning process to end')

"""CannulateClient, the stack's one client of the ``cannulate`` action, against a real navigator_node.

The navigator runs as a process (its entry point); the test plays
catheter_state and tip_pose (FakeFeedback) and drives the client from the
probe's node, whose executor only the waits spin: send, feedback, the
result as one object, cancel (also before the goal was accepted), an
unknown target, a rejected goal, and no server at all.
"""

from action_msgs.msg import GoalStatus
from rclpy.action import ActionServer, GoalResponse

from catheter_msgs.action import Cannulate
from catheter_navigation.cannulate_client import CannulateClient
from catheter_navigation.cannulation import Outcome
from tests.navigation.test_navigator_node import TIMEOUT, ActionUser, FakeFeedback, _navigator


def test_send_gives_feedback_then_a_cancel_ends_the_goal_with_one_result(graph, probe):
    _navigator(graph)
    FakeFeedback(probe)
    user = ActionUser(probe)
    goal = user.send('left_renal', timeout=30.0, max_wall_force=0.8)
    assert user.client.busy and user.client.target == 'left_renal'
    probe.wait_until(lambda: len(user.feedback) >= 2, TIMEOUT, 'feedback')
    assert isinstance(user.feedback[-1], Cannulate.Feedback) and user.feedback[-1].phase == 'retreat'
    assert user.cancel()
    ended = user.result(goal)
    assert ended.target == 'left_renal' and ended.goal_id == goal
    assert ended.outcome is Outcome.CANCELED and not ended.succeeded and ended.accepted
    assert ended.status == GoalStatus.STATUS_CANCELED and ended.result.error_code == Cannulate.Result.CANCELED
    assert ended.message == ended.result.error_msg == 'canceled'
    assert ended.result.time > 0.0
    assert not user.client.busy and user.client.target is None
    assert not user.client.cancel()   # nothing left to cancel


def test_a_cancel_before_the_acceptance_goes_out_with_it(graph, probe):
    _navigator(graph)
    FakeFeedback(probe)
    user = ActionUser(probe)
    results, cancels = [], []
    user.client.send('right_renal', on_result=results.append)
    assert user.client.cancel(on_done=cancels.append)   # no spin yet: the goal is not accepted
    probe.wait_until(lambda: results and cancels, TIMEOUT, 'the result and the cancel\'s answer')
    assert cancels == [True]
    (ended,) = results
    assert ended.outcome is Outcome.CANCELED and ended.status == GoalStatus.STATUS_CANCELED


def test_an_unknown_target_is_a_result_naming_the_branches(graph, probe):
    _navigator(graph)
    user = ActionUser(probe)
    ended = user.result(user.send('left_kidney'), timeout=5.0)
    assert ended.outcome is Outcome.UNKNOWN_TARGET and ended.status == GoalStatus.STATUS_ABORTED
    assert 'left_renal' in ended.message and ended.accepted and not user.client.busy


def test_a_rejected_goal_is_reported_as_a_result(probe):
    ActionServer(probe.node, Cannulate, 'rejecting', execute_callback=lambda handle: Cannulate.Result(),
                 goal_callback=lambda request: GoalResponse.REJECT)
    user = ActionUser(probe, 'rejecting')
    ended = user.result(user.send('left_renal', accept=False))
    assert ended.outcome is Outcome.CANCELED and ended.message == 'goal rejected'
    assert not ended.accepted and ended.status == GoalStatus.STATUS_UNKNOWN
    assert ended.result.error_code == Cannulate.Result.CANCELED and ended.result.error_msg == 'goal rejected'
    assert not user.client.busy


def test_without_a_server_the_goal_ends_at_once(probe):
    client = CannulateClient(probe.node, 'nobody_serves_this')
    results = []
    client.send('left_renal', on_result=results.append)
    (ended,) = results    # before send returned: nothing to wait for
    assert not client.server_ready and not client.busy
    assert ended.outcome is Outcome.CANCELED and not ended.accepted
    assert 'no nobody_serves_this action server' in ended.message

"""CannulateClient: the one client of navigator_node's ``cannulate`` action (catheter_msgs/action/Cannulate).

As nav2_simple_commander's BasicNavigator, but for nodes that run on an
executor with timers: nothing here spins or sleeps. ``send`` returns at
once; the goal's feedback and its end come back as callbacks on the node's
executor. Every way a goal can end is one :class:`CannulateResult`,
delivered once: the server's result, a goal the server rejected, no
server to send it to, or a transport that failed. A new ``send`` while a
goal runs preempts it at the server (which ends it CANCELED "preempted by
a new goal"); each goal's own ``on_result`` still says so.

The console, the demo's scripted clinician and the tests use it; it is an
rclpy adapter, the logic it talks to is :mod:`catheter_navigation.cannulation`.
"""

import uuid
from dataclasses import dataclass

from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from unique_identifier_msgs.msg import UUID

from catheter_msgs.action import Cannulate
from catheter_navigation.cannulation import Outcome


@dataclass(frozen=True)
class CannulateResult:
    """How one goal ended."""
    target: str
    goal_id: str       # the goal's UUID in hex (as the action's status and feedback topics carry it)
    outcome: Outcome   # the result's error_code (CANCELED for a goal the server never ran)
    message: str       # the result's error_msg, or why there is no result ('goal rejected', ...)
    result: object     # the catheter_msgs/action/Cannulate.Result (for a goal never run: code and message)
    status: int        # action_msgs/GoalStatus: SUCCEEDED, ABORTED, CANCELED; UNKNOWN for a goal never run

    @property
    def succeeded(self):
        return self.outcome is Outcome.NONE

    @property
    def accepted(self):
        """The server took the goal (whatever its outcome)."""
        return self.status != GoalStatus.STATUS_UNKNOWN


class _SentGoal:
    """One goal: what it asked, its callbacks, its handle once accepted."""

    def __init__(self, target, goal_id, on_feedback, on_result, on_accepted):
        self.target, self.goal_id = target, goal_id
        self.on_feedback, self.on_result, self.on_accepted = on_feedback, on_result, on_accepted
        self.handle = None
        self.cancel_requested = False
        self.on_cancel_done = None   # a cancel asked before the acceptance: its callback
        self.ended = False


class CannulateClient:
    """A ``cannulate`` action client on ``node`` (``action``: the action's name, remappable)."""

    def __init__(self, node, action='cannulate'):
        self.node = node
        self.action = action
        self._client = ActionClient(node, Cannulate, action)
        self._goal = None   # the newest goal, until it ended

    @property
    def server_ready(self):
        return self._client.server_is_ready()

    @property
    def busy(self):
        """A goal of this client is on its way or running."""
        return self._goal is not None

    @property
    def target(self):
        """The running goal's target, or None."""
        return self._goal.target if self._goal is not None else None

    def send(self, target, timeout=0.0, depth=0.0, max_wall_force=0.0, on_feedback=None, on_result=None,
             on_accepted=None):
        """Send a goal into branch ``target``; the goal's id (hex). Returns at once.

        ``timeout`` s, ``depth`` m, ``max_wall_force`` N: the goal's fields
        (0: the navigator's defaults). ``on_feedback(Cannulate.Feedback)``
        for each feedback, ``on_accepted()`` once the server took it,
        ``on_result(CannulateResult)`` once when it ended, however it did.
        Without a server the goal ends at once (``on_result`` is called
        before ``send`` returns).
        """
        goal_uuid = UUID(uuid=list(uuid.uuid4().bytes))
        goal = _SentGoal(target, bytes(goal_uuid.uuid).hex(), on_feedback, on_result, on_accepted)
        self._goal = goal
        if not self.server_ready:
            self._end(goal, Outcome.CANCELED, f'no {self.action} action server (navigator_node); nothing was sent')
            return goal.goal_id
        request = Cannulate.Goal(target=target, timeout=float(timeout), depth=float(depth),
                                 max_wall_force=float(max_wall_force))
        sent = self._client.send_goal_async(request, feedback_callback=lambda m: self._on_feedback(goal, m),
                                            goal_uuid=goal_uuid)
        sent.add_done_callback(lambda future: self._on_goal_response(goal, future))
        return goal.goal_id

    def cancel(self, on_done=None):
        """Ask the server to cancel the running goal; False when there is none. The goal's ``on_result``
        says how it ended; ``on_done(accepted)`` (optional) once the server answered the cancel."""
        goal = self._goal
        if goal is None:
            return False
        goal.cancel_requested = True
        if goal.handle is not None:
            self._request_cancel(goal, on_done)
        else:   # not accepted yet: the cancel goes out with the acceptance
            goal.on_cancel_done = on_done
        return True

    # -- the action's answers (the node's executor) ---------------------------------

    def _request_cancel(self, goal, on_done):
        def answered(future):
            try:
                accepted = bool(future.result().goals_canceling)
            except Exception:  # noqa: BLE001 (the transport failed: the goal's result will say)
                accepted = False
            if on_done is not None:
                on_done(accepted)
        goal.handle.cancel_goal_async().add_done_callback(answered)

    def _on_feedback(self, goal, message):
        if goal.on_feedback is not None and not goal.ended:
            goal.on_feedback(message.feedback)

    def _on_goal_response(self, goal, future):
        try:
            handle = future.result()
        except Exception as exc:  # noqa: BLE001 (report, never crash the node)
            return self._end(goal, Outcome.CANCELED, f'failed: {exc}')
        if not handle.accepted:
            return self._end(goal, Outcome.CANCELED, 'goal rejected')
        goal.handle = handle
        if goal.on_accepted is not None:
            goal.on_accepted()
        if goal.cancel_requested:
            self._request_cancel(goal, goal.on_cancel_done)
        handle.get_result_async().add_done_callback(lambda f: self._on_result(goal, f))

    def _on_result(self, goal, future):
        try:
            answer = future.result()
        except Exception as exc:  # noqa: BLE001
            return self._end(goal, Outcome.CANCELED, f'no result: {exc}', status=GoalStatus.STATUS_ABORTED)
        result = answer.result
        try:
            outcome = Outcome(result.error_code)
        except ValueError:   # a server newer than this client
            outcome = Outcome.GAVE_UP
        self._end(goal, outcome, result.error_msg, result, answer.status)

    def _end(self, goal, outcome, message, result=None, status=GoalStatus.STATUS_UNKNOWN):
        if goal.ended:
            return
        goal.ended = True
        if self._goal is goal:
            self._goal = None
        if result is None:
            result = Cannulate.Result(error_code=int(outcome), error_msg=message)
        if goal.on_result is not None:
            goal.on_result(CannulateResult(goal.target, goal.goal_id, outcome, message, result, status))

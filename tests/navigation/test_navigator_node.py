"""navigator_node's ``cannulate`` action, as a ROS user drives it: the real entry point as a process.

The contract without the physics (the test plays catheter_state and
tip_pose): an unknown target, no tip pose, a bad tip pose, cancel and
preemption, the arming rule unsupervised, supervision, and a navigator
killed mid-goal (kinematics_node's command timeout holds the catheter). On the physics (sim_node, mujoco): a
goal into the left renal succeeds with its feedback and result filled in.
"""

import math
import time

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped

from catheter_common.config_files import INSERTION_STAGE_FILE, config_file
from catheter_common.qos import DIAGNOSTICS_QOS, STATE_QOS
from catheter_msgs.action import Cannulate
from catheter_msgs.msg import BendVelocity, CatheterState, SegmentState, Supervision
from catheter_navigation.cannulate_client import CannulateClient
from catheter_teleop.fake_pad import AXIS_FULL
from tests.teleop.test_handover_nodes import HANDOVER
from tests.teleop.test_joystick_node import DEADMAN, LX, device_graph  # noqa: F401 (a fixture)

TIMEOUT = 20.0   # s: the longest wait of a step


class ActionUser:
    """The test's CannulateClient (the stack's one client of the action) on the probe's node, with
    bounded waits."""

    def __init__(self, probe, action='cannulate'):
        self.probe = probe
        self.client = CannulateClient(probe.node, action)
        probe.wait_until(lambda: self.client.server_ready, TIMEOUT, f'the {action} action server')
        self.feedback = []
        self.results = {}   # goal id -> CannulateResult

    def send(self, target, accept=True, **fields):
        """The goal's id, once the server answered it (``accept``: assert it took it)."""
        accepted = []
        goal = self.client.send(target, on_feedback=self.feedback.append, on_accepted=lambda: accepted.append(1),
                                on_result=lambda ended: self.results.__setitem__(ended.goal_id, ended), **fields)
        self.probe.wait_until(lambda: accepted or goal in self.results, TIMEOUT, f'the goal {target} to be answered')
        assert bool(accepted) == accept, self.results.get(goal)
        return goal

    def result(self, goal, timeout=TIMEOUT):
        self.probe.wait_until(lambda: goal in self.results, timeout, 'the goal\'s result')
        return self.results[goal]

    def cancel(self):
        """Cancel the newest goal; whether the server accepted the cancel."""
        answers = []
        assert self.client.cancel(on_done=answers.append)
        self.probe.wait_until(lambda: answers, TIMEOUT, 'the cancel to be answered')
        return answers[0]


class FakeFeedback:
    """catheter_state and tip_pose as the handle and a tracker would publish them, at 50 Hz."""

    def __init__(self, probe, tip=(0.0, 0.0, 0.12)):
        self.probe = probe
        self.state_pub = probe.publisher('catheter_state', CatheterState, STATE_QOS)
        self.tip_pub = probe.publisher('tip_pose', PoseStamped, STATE_QOS)
        self.tip = list(tip)
        self.publish_tip = True
        self.mode = CatheterState.MODE_BEND
        self.segments = 2
        probe.node.create_timer(0.02, self.publish)

    def publish(self):
        state = CatheterState(mode=self.mode, measured=[SegmentState()] * self.segments)
        state.header.stamp = self.probe.node.get_clock().now().to_msg()
        self.state_pub.publish(state)
        if self.publish_tip:
            pose = PoseStamped()
            pose.header.stamp = state.header.stamp
            pose.header.frame_id = 'catheter_base'
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = self.tip
            pose.pose.orientation.w = 1.0
            self.tip_pub.publish(pose)


STAGE_PARAMETERS = {'insertion_limits': [-0.09, 0.13]}   # the aorta's travel, on the shared stage file


def _handle(graph, **sim_params):
    """sim_node and kinematics_node with the insertion stage, as the demo starts them."""
    stage_file_args = ['--params-file', str(config_file('catheter_common', INSERTION_STAGE_FILE))]
    graph.start('sim_node', params={**STAGE_PARAMETERS, **sim_params}, ros_args=stage_file_args)
    graph.start('kinematics_node', params=STAGE_PARAMETERS, ros_args=stage_file_args)


def _navigator(graph, **params):
    return graph.start('navigator_node', params={'require_supervision': False, 'tip_pose_wait': 1.0, **params})


def _moving(message):
    return any(message.u_rate) or any(message.v_rate) or message.insertion_rate != 0.0


def test_an_unknown_target_ends_at_once_naming_the_branches(graph, probe):
    _navigator(graph)
    user = ActionUser(probe)
    handle = user.send('left_kidney')
    answer = user.result(handle, timeout=5.0)
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.error_code == Cannulate.Result.UNKNOWN_TARGET
    assert 'left_renal' in answer.result.error_msg


def test_without_a_tip_pose_the_goal_ends_no_tip_pose_and_nothing_moves(graph, probe):
    _navigator(graph)
    feedback = FakeFeedback(probe)
    feedback.publish_tip = False
    commands = probe.collect('bend_velocity', BendVelocity)
    user = ActionUser(probe)
    answer = user.result(user.send('left_renal'), timeout=10.0)
    assert answer.result.error_code == Cannulate.Result.NO_TIP_POSE
    assert 'tip_pose' in answer.result.error_msg
    assert not any(_moving(m) for m in commands.messages)


def test_a_bad_tip_pose_is_refused_with_a_diagnostic_and_the_last_good_one_holds(graph, probe):
    _navigator(graph)
    feedback = FakeFeedback(probe)
    diagnostics = probe.collect('diagnostics', DiagnosticArray, DIAGNOSTICS_QOS)
    user = ActionUser(probe)
    handle = user.send('left_renal')
    probe.wait_until(lambda: user.feedback, TIMEOUT, 'feedback')
    feedback.tip = [math.nan, 0.0, 0.12]
    diagnostics.wait_for(lambda m: any(s.name == 'navigator: input tip_pose' and s.level == DiagnosticStatus.WARN
                                            for s in m.status),
                         timeout=TIMEOUT, what='a WARN on tip_pose')
    feedback.tip = [0.3, 0.0, 0.12]   # 0.3 m away in one sample: no catheter moves so fast
    probe.spin_for(0.5)
    assert all(math.isfinite(f.tip.pose.position.x) and abs(f.tip.pose.position.x) < 0.01 for f in user.feedback)
    assert user.cancel()
    assert user.result(handle).result.error_code == Cannulate.Result.CANCELED


def test_a_catheter_state_it_cannot_steer_on_is_refused_and_the_goal_goes_on(graph, probe):
    navigator = _navigator(graph)
    feedback = FakeFeedback(probe)
    diagnostics = probe.collect('diagnostics', DiagnosticArray, DIAGNOSTICS_QOS)
    user = ActionUser(probe)
    handle = user.send('left_renal')
    probe.wait_until(lambda: user.feedback, TIMEOUT, 'feedback')
    feedback.segments = 1   # a handle of another robot on the same topic
    diagnostics.wait_for(lambda m: any(s.name == 'navigator: input catheter_state'
                                       and s.level == DiagnosticStatus.WARN for s in m.status),
                         timeout=TIMEOUT, what='a WARN on catheter_state')
    feedback.segments = 2
    probe.spin_for(0.5)
    assert navigator.alive(), navigator.output()
    assert '1 measured segments for 2' in navigator.output()
    assert user.cancel()
    assert user.result(handle).result.error_code == Cannulate.Result.CANCELED


def test_feedback_then_cancel_holds_still_and_a_new_goal_preempts(graph, probe):
    _navigator(graph)
    FakeFeedback(probe)
    commands = probe.collect('bend_velocity', BendVelocity)
    user = ActionUser(probe)
    first = user.send('left_renal')
    probe.wait_until(lambda: len(user.feedback) >= 3, TIMEOUT, 'feedback')
    latest = user.feedback[-1]
    assert latest.phase == 'retreat' and latest.attempt == 1
    assert latest.tip.header.frame_id == 'catheter_base'
    assert latest.distance_to_ostium > 0.0 and latest.elapsed > 0.0
    commands.wait_for(_moving, timeout=TIMEOUT, what='motion towards the start')
    # a new goal preempts: the first ends aborted, the second runs
    second = user.send('right_renal')
    preempted = user.result(first)
    assert preempted.status == GoalStatus.STATUS_ABORTED
    assert preempted.result.error_code == Cannulate.Result.CANCELED and 'preempted' in preempted.result.error_msg
    # a cancel is accepted while the goal runs; the catheter then holds still
    assert user.cancel()
    canceled = user.result(second)
    assert canceled.status == GoalStatus.STATUS_CANCELED
    assert canceled.result.error_code == Cannulate.Result.CANCELED
    probe.spin_for(0.3)
    assert not _moving(commands.latest)   # the goal ended with a zero
    commands.clear()
    probe.spin_for(1.0)
    assert not any(_moving(m) for m in commands.messages)   # nothing moves without a goal


def test_unsupervised_a_goal_presses_by_the_arming_rule_and_again_when_kinematics_node_holds(graph, probe):
    """Zeros until catheter_state shows one in force (catheter_common.arming), then motion; when
    kinematics_node holds while the goal moves (a command timeout), the zeros again, said once."""
    navigator = _navigator(graph)
    feedback = FakeFeedback(probe)
    feedback.mode = CatheterState.MODE_HOLD   # kinematics_node has taken no zero yet
    commands = probe.collect('bend_velocity', BendVelocity)
    user = ActionUser(probe)
    user.send('left_renal')
    commands.wait_for_count(40, timeout=TIMEOUT)
    assert not any(_moving(m) for m in commands.messages)   # zeros only, however long
    feedback.mode = CatheterState.MODE_BEND
    commands.wait_for(_moving, timeout=TIMEOUT, what='motion once a zero is in force')
    feedback.mode = CatheterState.MODE_HOLD   # timed out: it waits for a fresh zero
    commands.wait_for(lambda m: not _moving(m), timeout=TIMEOUT, what='a zero to arm it again')
    probe.wait_until(lambda: 'kinematics_node holds: sending a zero to arm it again' in navigator.output(),
                     TIMEOUT, 'the re-arm logged')
    count = len(commands.messages)
    probe.spin_for(0.5)
    assert not any(_moving(m) for m in commands.messages[count:])
    assert navigator.output().count('kinematics_node holds: sending a zero to arm it again') == 1
    feedback.mode = CatheterState.MODE_BEND
    commands.wait_for(_moving, timeout=TIMEOUT, what='motion again')


def test_supervised_it_moves_only_while_handed_over_and_the_operator_takes_over(graph, probe):
    graph.start('navigator_node', params={'tip_pose_wait': 1.0})   # require_supervision: true
    FakeFeedback(probe)
    relayed = probe.collect('navigation/bend_velocity', BendVelocity)
    direct = probe.collect('bend_velocity', BendVelocity)
    supervision = probe.publisher('supervision', Supervision, STATE_QOS)
    state = {'value': Supervision.IDLE}

    def publish():
        message = Supervision(state=state['value'], source='joystick')
        message.header.stamp = probe.node.get_clock().now().to_msg()
        supervision.publish(message)

    probe.node.create_timer(0.02, publish)
    user = ActionUser(probe)
    handle = user.send('left_renal')
    relayed.wait_for_count(20, timeout=TIMEOUT)
    assert not any(_moving(m) for m in relayed.messages)   # IDLE: the goal waits for the handover
    state['value'] = Supervision.AUTONOMY
    relayed.wait_for(_moving, timeout=TIMEOUT, what='motion once handed over')
    state['value'] = Supervision.IDLE
    relayed.wait_for(lambda m: not _moving(m), timeout=2.0, what='a zero once released')
    state['value'] = Supervision.OPERATOR
    answer = user.result(handle)
    assert answer.result.error_code == Cannulate.Result.OPERATOR_TOOK_OVER
    assert not direct.messages   # supervised, it never writes kinematics_node's command itself


def test_a_navigator_killed_mid_goal_leaves_the_catheter_held_by_the_command_timeout(graph, probe):
    _handle(graph, backend='kinematic')
    navigator = _navigator(graph)
    states = probe.collect('catheter_state', CatheterState, STATE_QOS)
    states.wait_for(lambda m: m.mode != CatheterState.MODE_WAITING, timeout=TIMEOUT, what='kinematics_node')
    tips = probe.publisher('tip_pose', PoseStamped, STATE_QOS)

    def publish_tip():   # a tracker's tip, still: the navigator steers the stage towards its start
        pose = PoseStamped()
        pose.header.frame_id = 'catheter_base'
        pose.pose.position.z, pose.pose.orientation.w = 0.12, 1.0
        tips.publish(pose)

    probe.node.create_timer(0.02, publish_tip)
    user = ActionUser(probe)
    user.send('left_renal')
    states.wait_for(lambda m: m.mode == CatheterState.MODE_BEND and m.insertion_commanded < -0.005,
                    timeout=TIMEOUT, what='the navigator moving the stage')
    graph.kill(navigator)
    held = states.wait_for(lambda m: m.mode == CatheterState.MODE_HOLD, timeout=2.0, what='hold')
    probe.spin_for(1.0)
    assert abs(states.latest.insertion_commanded - held.insertion_commanded) < 1e-4


@pytest.mark.timeout(240)
def test_on_the_physics_a_goal_enters_the_left_renal_with_its_feedback_and_result(graph, probe):
    _handle(graph, backend='mujoco', scene='cranial_phantom')
    _navigator(graph)
    probe.collect('tip_pose', PoseStamped, STATE_QOS).wait_for(timeout=60.0, what='the physics\' tip_pose')
    user = ActionUser(probe)
    answer = user.result(user.send('left_renal', timeout=90.0), timeout=120.0)
    result = answer.result
    assert answer.status == GoalStatus.STATUS_SUCCEEDED, result.error_msg
    assert result.error_code == Cannulate.Result.NONE and result.error_msg == ''
    assert result.depth_past_ostium > 0.0 and result.heading_error < math.radians(20.0)
    assert 0.0 < result.max_wall_force < 1.0 and 0.0 <= result.mean_wall_force <= result.max_wall_force
    assert result.path_length > 0.03 and result.time > 1.0 and result.attempts == 1
    phases = [f.phase for f in user.feedback]
    assert {'retreat', 'aim', 'slide'} <= set(phases) and phases[-1] in ('turn', 'advance', 'dwell')
    depths = np.array([f.depth_past_ostium for f in user.feedback])
    assert depths[-1] > depths[0]


def test_the_operators_pad_hands_over_to_the_navigator_release_stops_and_a_stick_takes_over(
        device_graph, graph, probe):  # noqa: F811
    """joystick_node and navigator_node as processes: the navigator moves the catheter only
    through the pad's handover; releasing the button stops the motion at once (well within
    kinematics_node's 0.2 s command_timeout); a stick ends the goal OPERATOR_TOOK_OVER."""
    pad, _, topics = device_graph
    bend = topics['bend']
    graph.start('navigator_node', params={'tip_pose_wait': 1.0})   # require_supervision: true
    FakeFeedback(probe)
    user = ActionUser(probe)
    handle = user.send('left_renal')
    probe.wait_until(lambda: user.feedback, TIMEOUT, 'feedback')
    probe.spin_for(0.5)
    assert not any(_moving(m) for m in bend.messages)   # no handover: nothing reaches kinematics_node
    pad.button(HANDOVER, True)
    pad.button(DEADMAN, True)
    bend.wait_for(_moving, timeout=TIMEOUT, what="the navigator's motion relayed")
    pad.button(HANDOVER, False)
    released = time.monotonic()
    stopped = bend.wait_for(lambda m: not _moving(m), timeout=2.0, what='a zero on release')
    assert bend.arrivals[bend.messages.index(stopped)] - released < 0.2
    probe.spin_for(0.3)
    assert not _moving(bend.latest)
    pad.button(HANDOVER, True)
    bend.wait_for(_moving, timeout=TIMEOUT, what='the relay again')
    pad.axis(LX, AXIS_FULL)    # the operator steers: the goal ends
    answer = user.result(handle)
    assert answer.result.error_code == Cannulate.Result.OPERATOR_TOOK_OVER

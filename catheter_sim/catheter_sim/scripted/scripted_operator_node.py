"""scripted_operator: the demo's operator, steering into every target of a scene.

Plans one pose per target at start (see ``catheter_sim.scripted.scripted_operator``), then at
``rate`` turns the measured configuration (``catheter_state``) and the
evaluator's ``task_progress`` into ``bend_velocity`` commands (bend mode,
with the stage's insertion rate), as a surgeon with one stick per segment
would. When every target is reached it sends one zero command and idles.
Like a gamepad's deadman press, it starts with zero commands (they arm
kinematics_node), and if kinematics_node holds while it commands motion (a
command timeout on a starved machine disarmed it) it sends a zero again.
"""

import numpy as np
from rclpy.node import Node

from catheter_common.entry import run
from catheter_common.params import ConfigurationError, Param, declare_parameters
from catheter_common.qos import COMMAND_QOS, STATE_QOS
from catheter_kinematics.robot_parameters import declare_robot_model
from catheter_msgs.msg import BendVelocity, CatheterState, TaskProgress
from catheter_sim.scenes.scene import load_scene
from catheter_sim.scripted.scripted_operator import (OperatorSettings, Phase, ScriptedOperator,
                                                     plan_session)

PARAMETERS = {
    'scene': Param('aorta', 'Task scene: a bundled name (aorta, rings) or a path to a scene YAML file.'),
    'rate': Param(50.0, 'Command rate, Hz (as a gamepad teleop while the deadman is held).',
                  min=1.0, max=500.0),
    'max_bend_rate': Param(0.5, 'Largest commanded bending rate per component, rad/s.', min=0.01, max=5.0),
    'max_insertion_rate': Param(0.01, 'Largest commanded insertion rate, m/s.', min=1e-4, max=0.1),
    'dwell_time': Param(0.5, 'Time held at each target, s.', min=0.0, max=10.0),
}
ARMING_TICKS = 5       # zero commands sent once kinematics_node listens, before the first motion
REARM_AFTER = 0.3      # s of 'hold' while commanding motion before sending a zero again


class OperatorNode(Node):

    def __init__(self, **kwargs):
        super().__init__('scripted_operator', **kwargs)
        model = declare_robot_model(self)
        p = self.params = declare_parameters(self, PARAMETERS)
        try:
            scene = load_scene(p.scene)
            waypoints = plan_session(model, scene)
        except ValueError as exc:
            raise ConfigurationError(f"parameter 'scene' ({p.scene}): {exc}") from None
        settings = OperatorSettings(max_bend_rate=p.max_bend_rate, max_insertion_rate=p.max_insertion_rate,
                                    dwell_time=p.dwell_time)
        self.operator = ScriptedOperator(waypoints, settings, retract_between=not scene.rings)
        self.state = None
        self.reached = set()
        self.finished = False
        self.zeros_left = ARMING_TICKS
        self.moving = False       # the last command published was not zero
        self.held_since = None    # ns: kinematics_node holds although we command motion
        self.commands = self.create_publisher(BendVelocity, 'bend_velocity', COMMAND_QOS)
        self.create_subscription(CatheterState, 'catheter_state', self.on_state, STATE_QOS)
        self.create_subscription(TaskProgress, 'task_progress', self.on_progress, STATE_QOS)
        self.create_timer(1.0 / p.rate, self.on_tick)
        self.get_logger().info(f'scene {scene.name}: planned {[w.target for w in waypoints]}')

    def on_state(self, message):
        self.state = message

    def on_progress(self, message):
        self.reached = {name for name, done in zip(message.targets, message.reached) if done}

    def on_tick(self):
        state = self.state
        if state is None or state.mode in (CatheterState.MODE_WAITING, CatheterState.MODE_ESTOP) \
                or self.finished:
            return
        now = self.get_clock().now()
        if self._send_zero(state, now):
            return
        q = np.array([[s.u, s.v] for s in state.measured]).ravel()
        before = self.operator.phase
        bend, stage = self.operator.step(now.nanoseconds * 1e-9, q, state.insertion_measured, self.reached)
        if self.operator.phase is not before:
            target = self.operator.current.target if self.operator.current else '-'
            self.get_logger().info(f'{self.operator.phase.value} ({target})')
        message = BendVelocity(u_rate=bend[0::2].tolist(), v_rate=bend[1::2].tolist(), insertion_rate=stage)
        message.header.stamp = now.to_msg()
        self.commands.publish(message)  # the last one, when done, is all zeros
        self.moving = bool(np.any(bend) or stage)
        if self.operator.phase is Phase.DONE:
            self.finished = True
            self.get_logger().info('every target reached')

    def on_exit(self):
        """An operator that stops lets go: one zero while moving (run() waits for its acknowledgement)."""
        if self.moving and self.state is not None:
            self._publish_zero(self.state, self.get_clock().now())

    def _send_zero(self, state, now):
        """Publish a zero instead of motion while arming kinematics_node; True if it did."""
        if self.moving and state.mode == CatheterState.MODE_HOLD:
            if self.held_since is None:
                self.held_since = now.nanoseconds
            elif (now.nanoseconds - self.held_since) * 1e-9 > REARM_AFTER:
                self.get_logger().info('kinematics_node holds: sending a zero to arm it again')
                self.zeros_left = 1
        else:
            self.held_since = None
        if not self.zeros_left:
            return False
        if self.commands.get_subscription_count() > 0:  # a zero nobody hears arms nothing
            self.zeros_left -= 1
        self._publish_zero(state, now)
        return True

    def _publish_zero(self, state, now):
        zero = BendVelocity(u_rate=[0.0] * len(state.measured), v_rate=[0.0] * len(state.measured))
        zero.header.stamp = now.to_msg()
        self.commands.publish(zero)
        self.moving, self.held_since = False, None


def main(args=None):
    return run(OperatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())

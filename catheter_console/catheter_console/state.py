"""What the console shows, built from the graph's messages into one JSON-ready snapshot (no rclpy).

The node hands every message it receives to :class:`ConsoleState` (the
messages are read by their fields only, so the tests build them without a
ROS context) and, at its rate, sends :meth:`ConsoleState.snapshot` to the
page. The catheter is the physical ``backbone`` where sim_node's physics
publishes one (fresh within ``stale_after`` s), else the model's shape
from ``catheter_state``; the tip is ``tip_pose`` where published, else the
model's. The handle's state (sim_node's ``axes``, driver_node's ``bus``
diagnostic), the teleop's (keyboard_node's ``keyboard``, joystick_node's
``pad``) and the navigator's goal come from ``diagnostics`` and the
``cannulate`` action's feedback and status topics. The planning query's
answer (navigator_node's ``plan_cannulation``) is :class:`PlanningView`'s,
sent to the page when it changes rather than in every snapshot.
"""

import math

import numpy as np

from catheter_common.names import HandleState
from catheter_console.views import force_colour

LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
HANDLE_STATUSES = ('axes', 'bus')          # sim_node's, driver_node's summary
TELEOP_STATUSES = ('keyboard', 'pad')      # keyboard_node's, joystick_node's
NAVIGATOR_STATUS = 'goal'                  # navigator_node's
# action_msgs/GoalStatus values
GOAL_STATUSES = {0: 'unknown', 1: 'accepted', 2: 'executing', 3: 'canceling', 4: 'succeeded',
                 5: 'canceled', 6: 'aborted'}
ACTIVE_GOAL = (1, 2, 3)


def level_of(status):
    """A DiagnosticStatus' level as an int (rclpy gives a byte field as bytes)."""
    level = status.level
    if isinstance(level, (bytes, bytearray)):
        return level[0] if level else 0
    return int(level)


def finite_points(points):
    """The rows of an (N, 3) array that are all finite, as rounded lists (m)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    return [[round(float(x), 5) for x in p] for p in points[np.all(np.isfinite(points), axis=1)]]


def _xyz(p):
    return np.array([p.x, p.y, p.z], dtype=float)


def _finite(value, default=None):
    value = float(value)
    return value if math.isfinite(value) else default


def _uuid(goal_id):
    return bytes(getattr(goal_id, 'uuid', goal_id)).hex()


# What the planning panel says of navigator_node's plan_cannulation service
NO_PLANNER, PLANNING, PLANNED, PLANNING_FAILED = 'no planner', 'planning', 'planned', 'failed'


def verdict_json(verdict):
    """A catheter_msgs/msg/ReachVerdict as plain data (read by its fields; NaN as None: JSON has no NaN)."""
    return {'target': verdict.target, 'access': verdict.access, 'from_above': bool(verdict.from_above),
            'reachable': bool(verdict.reachable), 'way_in': verdict.way_in, 'reason': verdict.reason,
            'predicted_max_force': _finite(verdict.predicted_max_force),
            'predicted_time': _finite(verdict.predicted_time), 'recommended': bool(verdict.recommended)}


class PlanningView:
    """The planning panel: the status of the planning query and the verdicts of its last answer.

    ``version`` counts the changes, so that the node sends the panel to the page only when it changed.
    """

    def __init__(self, service='plan_cannulation'):
        self.service = service
        self.status, self.message, self.rows = NO_PLANNER, f'no {service} service (navigator_node)', []
        self.answers = 0     # answers received
        self.version = 0

    def _set(self, status, message, rows=None):
        self.status, self.message = status, message
        if rows is not None:
            self.rows = rows
        self.version += 1

    def absent(self):
        """The service is not (or no longer) there: nothing to show."""
        if self.status != NO_PLANNER:
            self._set(NO_PLANNER, f'no {self.service} service (navigator_node)', [])

    def asked(self):
        self._set(PLANNING, f'asked {self.service} (its first answer plans every target from every access)')

    def answered(self, response):
        """A PlanCannulation response (read by its fields)."""
        self.answers += 1
        if response.success:
            self._set(PLANNED, response.message, [verdict_json(v) for v in response.verdicts])
        else:
            self._set(PLANNING_FAILED, response.message, [])

    def failed(self, message):
        """The call itself failed (the transport)."""
        self._set(PLANNING_FAILED, message, [])

    def json(self):
        return {'type': 'planning', 'status': self.status, 'message': self.message, 'rows': list(self.rows),
                'answers': self.answers}


class ForceGauge:
    """The largest wall contact force now and on this approach, N.

    An approach starts with the first sample, and again with each target
    reached and each navigation goal started (:meth:`new_approach`).
    """

    def __init__(self):
        self.now = 0.0
        self.approach = 0.0

    def update(self, max_force):
        self.now = max_force if math.isfinite(max_force) and max_force >= 0 else 0.0
        self.approach = max(self.approach, self.now)

    def new_approach(self):
        self.approach = self.now


class ConsoleState:
    """The latest of everything the page shows.

    ``model``: a CatheterModel (``backbone_points``), for the model's shape;
    ``threshold``: the wall force of the gauge's line and the colour scale's
    red, N; ``stale_after``: s after which a physical backbone or tip pose
    no longer stands for the catheter (the model's shape is drawn again).
    """

    def __init__(self, model, threshold=1.0, points_per_segment=10, stale_after=1.0):
        self.model = model
        self.threshold = threshold
        self.points_per_segment = points_per_segment
        self.stale_after = stale_after
        self.catheter_state = None
        self.model_points = []
        self.model_tip = None
        self.backbone = None          # (time s, points)
        self.tip_pose = None          # (time s, [x, y, z])
        self.contacts = []
        self.contacts_time = -math.inf
        self.gauge = ForceGauge()
        self.progress = None
        self.diagnostics = {}         # name -> (time s, dict)
        self.goal = None              # the navigation goal in view: dict
        self.goal_targets = {}        # goal uuid hex -> target (the console's own goals)
        self.last_control = None      # the answer to the last control: dict
        self.refused = 0              # malformed messages from the page
        self._model_dirty = False
        self._backbone_message = self._tip_message = self._contacts_message = None   # (time s, message)

    # -- messages in ---------------------------------------------------------------

    # The state topics come at the handle's rate (100 Hz) and the page at 20 Hz: a callback keeps
    # the message, and the snapshot derives what it shows from the newest one only.

    def on_catheter_state(self, message):
        self.catheter_state = message
        self._model_dirty = True

    def _update_model_shape(self):
        message = self.catheter_state
        self._model_dirty = False
        if message is None or not message.measured:
            return   # 'waiting': kinematics_node has no joint_states yet
        q = np.array([[s.u, s.v] for s in message.measured], dtype=float).ravel()
        insertion = float(message.insertion_measured)
        if not np.all(np.isfinite(q)) or not math.isfinite(insertion) or self.model is None:
            return
        if q.size != 2 * self.model.n_segments:
            return
        self.model_points = finite_points(self.model.backbone_points(q, self.points_per_segment, insertion))
        self.model_tip = self.model_points[-1] if self.model_points else None

    def on_backbone(self, message, now):
        self._backbone_message = (now, message)

    def _update_backbone(self):
        now, message = self._backbone_message
        self._backbone_message = None
        points = finite_points([_xyz(p.pose.position) for p in message.poses]) if message.poses else []
        if len(points) >= 2:
            self.backbone = (now, points)

    def on_tip_pose(self, message, now):
        self._tip_message = (now, message)

    def _update_tip(self):
        now, message = self._tip_message
        self._tip_message = None
        tip = _xyz(message.pose.position)
        if np.all(np.isfinite(tip)):
            self.tip_pose = (now, [round(float(x), 5) for x in tip])

    def on_contacts(self, message, now):
        self._contacts_message = (now, message)
        self.gauge.update(float(message.max_force))   # every sample: the approach's largest is exact

    def _update_contacts(self):
        now, message = self._contacts_message
        self._contacts_message = None
        contacts = []
        for c in message.contacts:
            p, force = _xyz(c.position), float(c.force)
            if np.all(np.isfinite(p)) and math.isfinite(force):
                contacts.append({'position': [round(float(x), 5) for x in p], 'force': round(force, 4),
                                 'colour': force_colour(force, self.threshold), 'wall': c.wall})
        self.contacts, self.contacts_time = contacts, now

    def on_progress(self, message):
        before = sum(self.progress.reached) if self.progress is not None else 0
        self.progress = message
        if sum(message.reached) > before:
            self.gauge.new_approach()

    def on_diagnostics(self, message, now):
        for status in message.status:
            self.diagnostics[status.name] = (now, {
                'name': status.name, 'level': LEVELS.get(level_of(status), 'STALE'),
                'message': status.message, 'values': {kv.key: kv.value for kv in status.values}})

    def on_goal_sent(self, goal_uuid, target):
        self.goal_targets[goal_uuid] = target
        self.goal = {'id': goal_uuid, 'target': target, 'status': 'sent', 'feedback': None, 'result': None}
        self.gauge.new_approach()

    def on_goal_status(self, message):
        """action_msgs/GoalStatusArray: the newest goal's status (a goal of anyone's)."""
        if not message.status_list:
            return
        newest = max(message.status_list, key=lambda s: (s.goal_info.stamp.sec, s.goal_info.stamp.nanosec))
        uuid = _uuid(newest.goal_info.goal_id)
        if self.goal is None or self.goal['id'] != uuid:
            self.goal = {'id': uuid, 'target': self.goal_targets.get(uuid), 'status': 'accepted',
                         'feedback': None, 'result': None}
            self.gauge.new_approach()
        self.goal['status'] = GOAL_STATUSES.get(newest.status, 'unknown')

    def on_goal_feedback(self, message):
        """catheter_msgs Cannulate feedback message (goal_id + feedback)."""
        uuid, f = _uuid(message.goal_id), message.feedback
        if self.goal is None or self.goal['id'] != uuid:
            self.goal = {'id': uuid, 'target': self.goal_targets.get(uuid), 'status': 'executing',
                         'feedback': None, 'result': None}
        tip = _xyz(f.tip.pose.position)
        self.goal['feedback'] = {
            'phase': f.phase, 'attempt': int(f.attempt),
            'tip': [round(float(x), 5) for x in tip] if np.all(np.isfinite(tip)) else None,
            'distance_to_ostium': _finite(f.distance_to_ostium), 'depth_past_ostium': _finite(f.depth_past_ostium),
            'heading_error': _finite(f.heading_error), 'wall_force': _finite(f.wall_force),
            'max_wall_force': _finite(f.max_wall_force), 'elapsed': _finite(f.elapsed)}

    def on_goal_result(self, goal_uuid, error_code, error_msg):
        if self.goal is not None and self.goal['id'] == goal_uuid:
            self.goal['result'] = {'error_code': int(error_code), 'error_msg': error_msg}

    def on_control_answer(self, control, ok, message, now):
        self.last_control = {'control': control, 'ok': bool(ok), 'message': message, 'time': round(now, 3)}

    # -- derived -------------------------------------------------------------------

    def _status(self, suffixes, now, max_age):
        """The freshest diagnostic whose name ends in ': <suffix>' for one of ``suffixes``."""
        best = None
        for name, (time, status) in self.diagnostics.items():
            if now - time > max_age:
                continue
            if any(name.endswith(f': {s}') for s in suffixes) and (best is None or time > best[0]):
                best = (time, status)
        return best[1] if best else None

    def handle(self, now, max_age=5.0):
        status = self._status(HANDLE_STATUSES, now, max_age)
        if status is None:
            return None
        state = status['values'].get('state', status['message'])
        return {'node': status['name'].split(':')[0], 'state': state,
                'enabled': state == HandleState.ENABLED, 'estop': state == HandleState.ESTOP,
                'fault': state == HandleState.FAULT, 'level': status['level'],
                'message': status['message']}

    def teleop(self, now, max_age=5.0):
        status = self._status(TELEOP_STATUSES, now, max_age)
        if status is None:
            return None
        values = status['values']
        node = status['name'].split(':')[0]
        supervision = values.get('supervision', 'none')
        if 'engaged' in values:     # the pad: the deadman button
            deadman = values['engaged'] == 'True'
        else:                       # the keyboard: a live motion or handover key is its deadman
            deadman = values.get('moving') == 'True' or supervision in ('OPERATOR', 'AUTONOMY')
        mode = values.get('mode')
        if mode is None and self.catheter_state is not None:
            mode = self.catheter_state.mode
        try:
            speed = float(values.get('speed_scale', 'nan'))
        except ValueError:
            speed = math.nan
        return {'node': node, 'deadman': deadman, 'mode': mode, 'speed_scale': _finite(speed),
                'supervision': supervision, 'level': status['level'], 'message': status['message']}

    def catheter(self, now):
        if self.backbone is not None and now - self.backbone[0] <= self.stale_after:
            points, source = self.backbone[1], 'backbone'
        elif self.model_points:
            points, source = self.model_points, 'model'
        else:
            points, source = [], None
        if self.tip_pose is not None and now - self.tip_pose[0] <= self.stale_after:
            tip, tip_source = self.tip_pose[1], 'tip_pose'
        elif points:
            tip, tip_source = points[-1], source
        else:
            tip, tip_source = None, None
        return {'points': points, 'source': source, 'tip': tip, 'tip_source': tip_source}

    def navigation(self, now, max_age=5.0):
        """The goal in view; another client's target is named by navigator_node's ``goal`` diagnostic."""
        if self.goal is None:
            return None
        goal = dict(self.goal)
        if goal['target'] is None:
            status = self._status((NAVIGATOR_STATUS,), now, max_age)
            if status is not None:
                goal['target'] = status['values'].get('target')
        return goal

    def progress_json(self):
        p = self.progress
        if p is None:
            return None
        n = len(p.targets)

        def column(values, default):
            values = list(values)
            return [_finite(v, default) for v in values] if len(values) == n else [default] * n

        return {'scene': p.scene, 'targets': list(p.targets), 'reached': [bool(r) for r in p.reached],
                'reached_after': column(p.reached_after, None), 'max_wall_force': column(p.max_wall_force, None),
                'inside': list(p.inside), 'physical': bool(p.physical), 'done': bool(p.done)}

    def _derive(self):
        """What the newest messages show; each is read once, however many arrived since."""
        if self._model_dirty:
            self._update_model_shape()
        if self._backbone_message is not None:
            self._update_backbone()
        if self._tip_message is not None:
            self._update_tip()
        if self._contacts_message is not None:
            self._update_contacts()

    def snapshot(self, now, seq=0):
        """Everything the page shows now, as plain data (``now``: the node's clock, s)."""
        self._derive()
        contacts = self.contacts if now - self.contacts_time <= self.stale_after else []
        state = self.catheter_state
        diagnostics = sorted((s for t, s in self.diagnostics.values() if now - t <= 10.0),
                             key=lambda s: (-list(LEVELS.values()).index(s['level']), s['name']))
        return {
            'type': 'state', 'seq': seq, 'stamp': round(now, 3),
            'catheter': self.catheter(now),
            'contacts': contacts,
            'force': {'now': round(self.gauge.now, 4), 'approach': round(self.gauge.approach, 4),
                      'threshold': self.threshold},
            'mode': state.mode if state is not None else None,
            'insertion': _finite(state.insertion_measured) if state is not None else None,
            'active_limits': list(state.active_limits) if state is not None else [],
            'progress': self.progress_json(),
            'teleop': self.teleop(now),
            'handle': self.handle(now),
            'navigation': self.navigation(now),
            'diagnostics': [{k: s[k] for k in ('name', 'level', 'message')} for s in diagnostics],
            'last_control': self.last_control,
            'refused': self.refused,
        }

"""catheter_console's logic without ROS: access checks, the views and projections, the colour scale,
the snapshot built from messages, the controls a page may send, and the web server on loopback."""

import json
import math
import urllib.error
import urllib.request

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Path as PathMessage

from catheter_console import access, controls, views
from catheter_console.server import ConsoleServer, static_files
from catheter_console.state import NO_PLANNER, PLANNED, PLANNING, PLANNING_FAILED, ConsoleState, ForceGauge, \
    PlanningView
from catheter_kinematics import robot
from catheter_kinematics.model import CatheterModel
from catheter_msgs.msg import CatheterState, ContactPoint, ContactState, SegmentState, TaskProgress
from catheter_navigation import drawing
from catheter_navigation.centreline import Centreline
from catheter_navigation.vessel_map import load_scene
from tests.console.curved_scene import curved_scene
from tools import bootstrap

NO_NETWORK = urllib.request.build_opener(urllib.request.ProxyHandler({}))


# -- access ---------------------------------------------------------------------------

@pytest.mark.parametrize('host, loopback', [('127.0.0.1', True), ('127.0.0.2', True), ('::1', True),
                                            ('localhost', True), ('0.0.0.0', False), ('192.168.1.5', False),
                                            ('::', False), ('example.org', False)])
def test_loopback_addresses(host, loopback):
    assert access.is_loopback(host) == loopback


def test_a_network_address_needs_a_token_then_tls_and_the_error_names_each():
    access.check_configuration('127.0.0.1', '')
    access.check_configuration('127.0.0.1', '', tls=True)
    access.check_configuration('0.0.0.0', 'a-long-secret', tls=True)
    with pytest.raises(access.AccessError, match="parameter 'token'"):
        access.check_configuration('0.0.0.0', '')
    with pytest.raises(access.AccessError, match="parameter 'tls_certificate'"):
        access.check_configuration('0.0.0.0', 'a-long-secret')
    with pytest.raises(access.AccessError, match="parameter 'token'.*8 characters"):
        access.check_configuration('127.0.0.1', 'short')
    with pytest.raises(access.AccessError, match="parameter 'host'"):
        access.check_configuration('', '')


SECRET = 'the-secret-in-the-file'


def _token_file(tmp_path, text, mode=0o600):
    path = tmp_path / f'token-{len(list(tmp_path.iterdir()))}'
    path.write_text(text)
    path.chmod(mode)
    return path


def test_the_token_file_gives_its_first_line_and_is_refused_readable_by_others_or_not_a_token(tmp_path):
    assert access.read_token_file(_token_file(tmp_path, f'{SECRET}\nignored\n')) == SECRET
    assert access.read_token_file(_token_file(tmp_path, f'  {SECRET}\r\n', 0o400)) == SECRET
    refused = {'group or others': _token_file(tmp_path, SECRET, 0o640),
               'no such file': tmp_path / 'missing',
               'a directory': tmp_path,
               'empty': _token_file(tmp_path, '\n'),
               '8 characters': _token_file(tmp_path, 'short'),
               'no spaces': _token_file(tmp_path, 'a secret with spaces'),
               'not ASCII': _token_file(tmp_path, 'geheimnis-\u00e4\u00f6\u00fc')}
    for why, path in refused.items():
        content = path.read_bytes() if path.is_file() else b''
        with pytest.raises(access.AccessError, match=f"parameter 'token_file'.*{why}") as error:
            access.read_token_file(path)
        if content.strip():   # the message names the file, never what it holds
            assert content.strip().decode(errors='replace') not in str(error.value)


def test_a_token_is_compared_in_constant_time(monkeypatch):
    compared = []

    def compare_digest(a, b):
        compared.append((a, b))
        return a == b
    monkeypatch.setattr(access.hmac, 'compare_digest', compare_digest)
    headers = {'Host': '127.0.0.1:8080'}
    assert access.refusal('/?token=wrong-token', headers, 'a-long-secret', '127.0.0.1', 8080)
    assert access.refusal('/?token=a-long-secret', headers, 'a-long-secret', '127.0.0.1', 8080) is None
    assert compared == [(b'a-long-secret', b'wrong-token'), (b'a-long-secret', b'a-long-secret')]


def test_every_request_without_the_token_is_refused():
    headers = {'Host': '127.0.0.1:8080'}
    assert access.refusal('/', headers, '', '127.0.0.1', 8080) is None
    assert access.refusal('/', headers, 'a-long-secret', '127.0.0.1', 8080) == 'wrong or missing token'
    assert access.refusal('/?token=wrong-token', headers, 'a-long-secret', '127.0.0.1', 8080)
    assert access.refusal('/?token=a-long-secret', headers, 'a-long-secret', '127.0.0.1', 8080) is None
    cookie = {**headers, 'Cookie': f'other=1; {access.COOKIE}=a-long-secret'}
    assert access.refusal('/console.js', cookie, 'a-long-secret', '127.0.0.1', 8080) is None
    bearer = {**headers, 'Authorization': 'Bearer a-long-secret'}
    assert access.refusal('/ws', bearer, 'a-long-secret', '127.0.0.1', 8080, websocket=True) is None


def test_another_host_name_or_page_is_refused():
    assert access.refusal('/', {'Host': 'evil.example:8080'}, '', '127.0.0.1', 8080)   # DNS rebinding
    assert access.refusal('/', {'Host': '127.0.0.1:9999'}, '', '127.0.0.1', 8080)
    assert access.refusal('/', {}, '', '127.0.0.1', 8080)
    assert access.refusal('/', {'Host': 'localhost:8080'}, '', '127.0.0.1', 8080) is None
    assert access.refusal('/', {'Host': '[::1]:8080'}, '', '::1', 8080) is None
    page = {'Host': '127.0.0.1:8080', 'Origin': 'http://127.0.0.1:8080'}
    assert access.refusal('/ws', page, '', '127.0.0.1', 8080, websocket=True) is None
    other = {'Host': '127.0.0.1:8080', 'Origin': 'http://evil.example'}
    assert 'Origin' in access.refusal('/ws', other, '', '127.0.0.1', 8080, websocket=True)
    # over HTTPS the page's own Origin is https: the same host over http is another page
    assert access.refusal('/ws', page, '', '127.0.0.1', 8080, websocket=True, scheme='https')
    secure = {'Host': '127.0.0.1:8080', 'Origin': 'https://127.0.0.1:8080'}
    assert access.refusal('/ws', secure, '', '127.0.0.1', 8080, websocket=True, scheme='https') is None


# -- views ----------------------------------------------------------------------------

def test_the_scene_shapes_and_the_projections_of_the_biplane_views():
    scene = load_scene('cranial_phantom')
    shapes = views.scene_shapes(scene)
    assert {v['name'] for v in shapes['vessels']} == {v.name for v in scene.vessels}
    assert [t['name'] for t in shapes['targets']] == scene.targets
    # a straight vessel or branch stays a cylinder: its two end points
    assert shapes['vessels'][0]['centreline'] == [[0.0, 0.0, 0.0, 0.01], [0.0, 0.0, 0.22, 0.01]]
    assert all(len(b['centreline']) == 2 for b in shapes['branches']) and shapes['grafts'] == []
    camera = views.views(shapes['bounds'], aspect=4 / 3)
    low, high = np.array(shapes['bounds'][0]), np.array(shapes['bounds'][1])
    width, height = 400, 300
    for name in ('front', 'side'):
        view = camera[name]
        x, y = views.project(view['centre'], view, width, height)
        assert (x, y) == pytest.approx((200, 150))
        for corner in (low, high):   # everything the scene draws is inside both views
            x, y = views.project(corner, view, width, height)
            assert 0 <= x <= width and 0 <= y <= height, (name, corner, x, y)
    centre = np.array(camera['front']['centre'])
    # front: x to the right, z up, y (depth) does not move a point; side: y to the right
    right = views.project(centre + [0.01, 0.05, 0.0], camera['front'], width, height)
    up = views.project(centre + [0.0, 0.0, 0.01], camera['front'], width, height)
    assert right[0] > width / 2 and right[1] == pytest.approx(height / 2)
    assert up[1] < height / 2 and up[0] == pytest.approx(width / 2)
    side = views.project(centre + [0.05, 0.01, 0.0], camera['side'], width, height)
    assert side[0] > width / 2 and side[1] == pytest.approx(height / 2)


def test_a_curved_scene_is_drawn_along_its_centrelines_within_the_tolerance_in_a_small_message():
    scene = curved_scene()
    shapes = views.scene_shapes(scene)
    lines = {v.name: v.centreline for v in scene.vessels + scene.branches + scene.grafts}
    for drawn in shapes['vessels'] + shapes['branches'] + shapes['grafts']:
        rows = np.array(drawn['centreline'])
        line = lines[drawn['name']]
        assert np.allclose(rows[[0, -1], :3], line.points[[0, -1]], atol=1e-5)   # the ends kept
        s, radial = Centreline(rows[:, :3], rows[:, 3]).project(line.points)
        assert radial.max() <= drawing.DRAW_TOLERANCE + 2e-5, drawn['name']
        assert np.abs(np.interp(s, np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(rows[:, :3], axis=0), axis=1))]),
                                rows[:, 3]) - line.radii).max() <= drawing.DRAW_TOLERANCE + 2e-5, drawn['name']
    aorta, = shapes['vessels']
    assert 10 < len(aorta['centreline']) < 0.2 * len(lines['aorta'].points)   # 301 points in the file
    graft, = shapes['grafts']
    assert [f['target'] for f in graft['fenestrations']] == ['left_renal', 'right_renal']
    assert graft['fenestrations'][1]['radius'] == 0.0035
    hole = scene.grafts[0].fenestrations[0]
    assert graft['fenestrations'][0]['centre'] == pytest.approx(hole.centre, abs=1e-5)
    assert graft['fenestrations'][0]['normal'] == pytest.approx(hole.normal, abs=1e-5)
    low, high = np.array(shapes['bounds'][0]), np.array(shapes['bounds'][1])
    for line in lines.values():   # every lumen's wall is inside the bounds (the drawing is within its tolerance)
        line_low, line_high = drawing.ring_extents(line.rows())
        assert np.all(line_low >= low - 2 * drawing.DRAW_TOLERANCE) and np.all(line_high <= high + 2 * drawing.DRAW_TOLERANCE)
    # and they are tight: the top of the aorta is its open end's ring (a little tilted), not a radius above it
    assert lines['aorta'].points[-1, 2] < high[2] < lines['aorta'].points[-1, 2] + 0.3 * lines['aorta'].radii[-1]
    assert high[0] > np.max(lines['aorta'].points[:, 0])   # the bow, not the chord
    # what the console sends for a 300 mm curved aorta sampled every millimetre stays a few kB
    message = json.dumps({'scene': shapes, 'views': views.views(shapes['bounds'], 4 / 3), 'colours': views.colours()})
    assert len(message) < 6000, len(message)


def test_from_above_the_projections_keep_the_patient_upright_and_hold_the_scene():
    width, height = 400, 300
    for access in (None, 'aorta'):
        scene = curved_scene(access=access)
        shapes = views.scene_shapes(scene)
        axes = np.array(shapes['axes'])
        camera = views.views(shapes['bounds'], 4 / 3, axes)
        aorta = scene.vessels[0].centreline
        top, bottom = aorta.points[-1], aorta.points[0]   # the proximal end is cranial, in the file's frame
        renal = next(b for b in scene.branches if b.name == 'left_renal').point(0.04)   # on the patient's left
        for name in ('front', 'side'):
            view = camera[name]
            assert views.project(top, view, width, height)[1] < views.project(bottom, view, width, height)[1]
            for line in [v.centreline for v in scene.vessels + scene.branches + scene.grafts]:
                for p in line.points:   # every point of every lumen inside both views
                    x, y = views.project(p, view, width, height)
                    assert 0 <= x <= width and 0 <= y <= height, (access, name, p)
        # the front view as the AP C-arm: the patient's left on the image's right (radiological convention)
        assert views.project(renal, camera['front'], width, height)[0] > width / 2
        if access == 'aorta':
            assert scene.access_from_above and axes[2] @ [0.0, 0.0, 1.0] < -0.9   # catheter_base z runs caudally
        else:
            assert np.allclose(axes, np.eye(3))


def test_the_force_colour_scale_runs_from_yellow_to_red_at_the_threshold():
    assert views.force_colour(0.0, 1.0) == '#ffe600'
    assert views.force_colour(1.0, 1.0) == '#e60000'
    assert views.force_colour(5.0, 1.0) == '#e60000'
    assert views.force_colour(math.nan, 1.0) == '#e60000'
    greens = [views.hex_rgb(views.force_colour(f, 1.0))[1] for f in (0.0, 0.25, 0.5, 0.75, 1.0)]
    assert greens == sorted(greens, reverse=True)


# -- the snapshot ----------------------------------------------------------------------

def _model():
    return CatheterModel(robot.default())


def _state(q=(0.2, 0.0, 0.0, 0.3), insertion=0.01, mode='bend'):
    message = CatheterState(mode=mode, insertion_measured=insertion)
    message.measured = [SegmentState(u=q[0], v=q[1]), SegmentState(u=q[2], v=q[3])]
    return message


def _diagnostic(name, level, message='', **values):
    return DiagnosticStatus(name=name, level=bytes([level]), message=message,
                            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])


def test_the_catheter_is_the_physical_backbone_where_it_exists_else_the_model():
    state = ConsoleState(_model(), stale_after=1.0)
    assert state.snapshot(0.0)['catheter'] == {'points': [], 'source': None, 'tip': None, 'tip_source': None}
    state.on_catheter_state(_state())
    catheter = state.snapshot(0.0)['catheter']
    assert catheter['source'] == 'model' and len(catheter['points']) == 21 and catheter['tip_source'] == 'model'
    expected = _model().backbone_points(np.array([0.2, 0.0, 0.0, 0.3]), 10, 0.01)
    assert np.allclose(catheter['points'], expected, atol=1e-5)

    path = PathMessage()
    path.poses = [PoseStamped() for _ in range(3)]
    for i, pose in enumerate(path.poses):
        pose.pose.position.z = 0.01 * i
    path.poses[1].pose.position.x = math.nan   # a bad point is left out
    state.on_backbone(path, now=10.0)
    tip = PoseStamped()
    tip.pose.position.z = 0.021
    state.on_tip_pose(tip, now=10.0)
    catheter = state.snapshot(10.5)['catheter']
    assert catheter['source'] == 'backbone' and catheter['points'] == [[0, 0, 0], [0, 0, 0.02]]
    assert catheter['tip'] == [0, 0, 0.021] and catheter['tip_source'] == 'tip_pose'
    assert state.snapshot(11.5)['catheter']['source'] == 'model'   # stale: the physics stopped


def test_contacts_are_coloured_by_force_and_the_gauge_keeps_the_approachs_largest():
    state = ConsoleState(_model(), threshold=1.0)
    contacts = ContactState(max_force=0.8, contacts=[
        ContactPoint(position=Point(x=0.0, y=0.0, z=0.05), force=0.8, wall='aorta'),
        ContactPoint(position=Point(x=math.inf), force=0.1, wall='aorta')])
    state.on_contacts(contacts, now=1.0)
    snapshot = state.snapshot(1.0)
    assert [c['colour'] for c in snapshot['contacts']] == [views.force_colour(0.8, 1.0)]
    state.on_contacts(ContactState(max_force=0.2), now=1.1)
    assert state.snapshot(1.1)['force'] == {'now': 0.2, 'approach': 0.8, 'threshold': 1.0}
    progress = TaskProgress(targets=['a', 'b'], reached=[True, False], reached_after=[3.0, 0.0],
                            max_wall_force=[0.8, 0.0], max_penetration=[0.0, 0.0])
    state.on_progress(progress)   # a target reached: a new approach
    assert state.snapshot(1.2)['force']['approach'] == 0.2
    assert state.snapshot(1.2)['progress']['reached'] == [True, False]
    gauge = ForceGauge()
    gauge.update(math.nan)
    assert gauge.now == 0.0


def test_handle_teleop_and_diagnostics_from_the_nodes_statuses():
    state = ConsoleState(_model())
    state.on_catheter_state(_state(mode='tip'))
    state.on_diagnostics(DiagnosticArray(status=[
        _diagnostic('sim_node: axes', 1, 'estop', state='estop'),
        _diagnostic('keyboard_node: keyboard', 0, 'reading keys', moving=True, speed_scale=0.5,
                    supervision='OPERATOR'),
        _diagnostic('kinematics_node: controller', 2, 'at a limit')]), now=5.0)
    snapshot = state.snapshot(5.0)
    assert snapshot['handle'] == {'node': 'sim_node', 'state': 'estop', 'enabled': False, 'estop': True,
                                  'fault': False, 'level': 'WARN', 'message': 'estop'}
    assert snapshot['teleop'] == {'node': 'keyboard_node', 'deadman': True, 'mode': 'tip', 'speed_scale': 0.5,
                                  'supervision': 'OPERATOR', 'level': 'OK', 'message': 'reading keys'}
    assert [d['level'] for d in snapshot['diagnostics']] == ['ERROR', 'WARN', 'OK']   # worst first
    state.on_diagnostics(DiagnosticArray(status=[
        _diagnostic('joystick_node: pad', 0, 'pad connected', mode='bend', engaged=False, speed_scale=1.0,
                    supervision='IDLE')]), now=6.0)
    assert state.snapshot(6.0)['teleop']['deadman'] is False
    assert state.snapshot(6.0)['teleop']['mode'] == 'bend'
    assert state.snapshot(20.0)['handle'] is None   # the handle went quiet
    state.on_diagnostics(DiagnosticArray(status=[_diagnostic('driver_node: bus', 2, 'fault: overload',
                                                             state='fault', calibrated=True)]), now=21.0)
    handle = state.snapshot(21.0)['handle']   # driver_node's summary: the same panel
    assert (handle['node'], handle['fault'], handle['enabled'], handle['level']) == ('driver_node', True, False,
                                                                                      'ERROR')
    json.dumps(state.snapshot(6.0))   # JSON-ready


def test_a_navigation_goal_with_its_status_feedback_and_result():
    from action_msgs.msg import GoalInfo, GoalStatus, GoalStatusArray
    from catheter_msgs.action import Cannulate
    state = ConsoleState(_model())
    uuid = bytes(range(16))
    state.on_goal_sent(uuid.hex(), 'left_renal')
    info = GoalInfo()
    info.goal_id.uuid = list(uuid)
    state.on_goal_status(GoalStatusArray(status_list=[GoalStatus(goal_info=info, status=GoalStatus.STATUS_EXECUTING)]))
    feedback = Cannulate.Impl.FeedbackMessage()
    feedback.goal_id.uuid = list(uuid)
    feedback.feedback.phase = 'approach'
    feedback.feedback.distance_to_ostium = 0.012
    feedback.feedback.heading_error = math.nan
    state.on_goal_feedback(feedback)
    navigation = state.snapshot(0.0)['navigation']
    assert navigation['target'] == 'left_renal' and navigation['status'] == 'executing'
    assert navigation['feedback']['phase'] == 'approach' and navigation['feedback']['heading_error'] is None
    other = GoalInfo()
    other.goal_id.uuid = list(bytes(16))
    other.stamp.sec = 5   # a newer goal, another client's: navigator_node's diagnostic names its target
    state.on_diagnostics(DiagnosticArray(status=[_diagnostic('navigator: goal', 0, 'x', target='right_renal')]),
                         now=0.0)
    state.on_goal_status(GoalStatusArray(status_list=[GoalStatus(goal_info=info, status=GoalStatus.STATUS_EXECUTING),
                                                      GoalStatus(goal_info=other, status=GoalStatus.STATUS_EXECUTING)]))
    assert state.snapshot(0.0)['navigation']['target'] == 'right_renal'
    state.on_goal_status(GoalStatusArray(status_list=[GoalStatus(goal_info=info, status=GoalStatus.STATUS_EXECUTING)]))
    state.on_goal_result(uuid.hex(), 0, '')
    assert state.snapshot(0.0)['navigation']['result'] == {'error_code': 0, 'error_msg': ''}


def test_the_planning_panel_shows_the_verdicts_and_says_when_there_is_no_planner():
    from catheter_msgs.msg import ReachVerdict
    from catheter_msgs.srv import PlanCannulation
    view = PlanningView('plan_cannulation')
    assert view.json() == {'type': 'planning', 'status': NO_PLANNER, 'rows': [], 'answers': 0,
                           'message': 'no plan_cannulation service (navigator_node)'}
    version = view.version
    view.absent()
    assert view.version == version   # no change, nothing to send
    view.asked()
    assert view.status == PLANNING and view.version == version + 1
    groin = ReachVerdict(target='left_renal', access='left_iliac', reachable=False, reason='left_renal is out of '
                         'reach: its turn from the left_iliac access is 113 deg', predicted_max_force=math.nan,
                         predicted_time=math.nan)
    above = ReachVerdict(target='left_renal', access='aorta', from_above=True, reachable=True,
                         way_in='from above (the aorta access), sliding along the wall onto the ostium', predicted_max_force=0.07, predicted_time=15.6,
                         recommended=True)
    view.answered(PlanCannulation.Response(verdicts=[groin, above], success=True, message='1 target'))
    panel = view.json()
    json.dumps(panel, allow_nan=False)   # the page's JSON has no NaN
    assert panel['status'] == PLANNED and panel['answers'] == 1 and panel['message'] == '1 target'
    assert panel['rows'][0] == {'target': 'left_renal', 'access': 'left_iliac', 'from_above': False,
                                'reachable': False, 'way_in': '', 'reason': groin.reason,
                                'predicted_max_force': None, 'predicted_time': None, 'recommended': False}
    assert panel['rows'][1]['recommended'] and panel['rows'][1]['predicted_time'] == 15.6
    view.asked()   # re-planning: the last verdicts stay until the answer
    assert view.status == PLANNING and len(view.rows) == 2
    view.answered(PlanCannulation.Response(success=False, message="unknown target 'heart'"))
    assert view.status == PLANNING_FAILED and view.rows == [] and 'heart' in view.message
    view.answered(PlanCannulation.Response(verdicts=[above], success=True, message='again'))
    view.absent()   # the navigator went away
    assert view.json()['status'] == NO_PLANNER and view.rows == []


# -- controls ----------------------------------------------------------------------------

def test_a_click_is_one_known_control_and_anything_else_is_refused():
    targets = ['left_renal']
    assert controls.parse_control('{"control": "estop"}', targets) == controls.Control('estop')
    assert controls.parse_control('{"control": "cannulate", "target": "left_renal"}', targets) \
        == controls.Control('cannulate', 'left_renal')
    for bad, reason in [('not json', 'not JSON'), ('[1]', 'object'), ('{"control": "fire"}', 'unknown control'),
                        ('{"control": "cannulate", "target": "heart"}', 'unknown target'),
                        ('{"control": "estop", "target": "left_renal"}', 'no target'),
                        ('{"control": "home", "speed": 9}', 'unknown fields'), ('x' * 1000, 'at most'),
                        (b'{"control": "estop"}', 'binary')]:
        with pytest.raises(controls.ControlError, match=reason):
            controls.parse_control(bad, targets)
    assert controls.parse_control('{"control": "replan"}', targets) == controls.Control('replan')
    with pytest.raises(controls.ControlError, match='no target'):
        controls.parse_control('{"control": "replan", "target": "left_renal"}', targets)
    assert controls.button_id('cannulate', 'left_renal') == 'cannulate_left_renal'
    assert controls.button_id('estop') == 'estop'


def test_the_throttle_lets_one_event_through_per_period():
    throttle = controls.Throttle(1.0)
    assert [throttle.allow(t) for t in (0.0, 0.5, 1.0, 1.2, 2.5)] == [True, False, True, False, True]
    assert throttle.held == 2


# -- the web server ------------------------------------------------------------------------

@pytest.fixture
def server(tmp_path):
    three = tmp_path / 'three'
    (three / 'build').mkdir(parents=True)
    (three / 'build' / 'three.module.js').write_text('export const x = 1;\n')
    received = []
    server = ConsoleServer('127.0.0.1', 0, 'a-long-secret', {'type': 'scene'}, three, received.append)
    server.start()
    server.received = received
    yield server
    server.stop()


def _get(url, headers=None):
    request = urllib.request.Request(url, headers=headers or {})
    try:
        with NO_NETWORK.open(request, timeout=10) as answer:
            return answer.status, answer.read(), answer.headers
    except urllib.error.HTTPError as error:
        return error.code, error.read(), error.headers


def test_the_server_serves_the_page_with_the_token_and_refuses_without(server, monkeypatch):
    base = f'http://127.0.0.1:{server.port}'
    assert server.url() == f'{base}/'   # never the token
    compared = []
    monkeypatch.setattr(access.hmac, 'compare_digest', lambda a, b: compared.append(b) or a == b)
    status, body, headers = _get(f'{base}/?token=a-long-secret')
    assert status == 200 and b'id="estop"' in body
    cookie = headers['Set-Cookie'].split(';')[0]
    assert _get(f'{base}/three/build/three.module.js', {'Cookie': cookie})[0] == 200
    assert _get(f'{base}/console.js', {'Cookie': cookie})[2]['Content-Type'].startswith('text/javascript')
    assert _get(f'{base}/')[0] == 403
    assert _get(f'{base}/?token=wrong-token-x')[0] == 403
    assert _get(f'{base}/../../etc/passwd', {'Cookie': cookie})[0] == 404
    assert _get(f'{base}/three/build/three.core.js', {'Cookie': cookie})[0] == 404   # not installed here
    assert server.refused == 2
    # the request's check and the cookie's choice alike: no == on the token anywhere
    assert compared[:2] == [b'a-long-secret', b'a-long-secret']
    assert 'Secure' not in headers['Set-Cookie']   # over HTTP a Secure cookie would never come back


def test_the_websocket_sends_the_scene_then_snapshots_and_hands_on_what_a_client_sends(server):
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect
    with pytest.raises(InvalidStatus, match='403'):
        connect(f'ws://127.0.0.1:{server.port}/ws', proxy=None, open_timeout=10)
    with pytest.raises(InvalidStatus, match='403'):
        connect(f'ws://127.0.0.1:{server.port}/ws?token=a-long-secret', proxy=None, open_timeout=10,
                origin='http://evil.example')
    with connect(f'ws://127.0.0.1:{server.port}/ws?token=a-long-secret', proxy=None, open_timeout=10) as client:
        assert json.loads(client.recv(timeout=10)) == {'type': 'scene'}
        from catheter_harness.waiting import wait_until
        wait_until(lambda: server.clients, 10, 'the client to be registered')
        server.publish({'type': 'state', 'seq': 1})
        assert json.loads(client.recv(timeout=10)) == {'type': 'state', 'seq': 1}
        client.send('{"control": "estop"}')
        client.send('garbage')
        wait_until(lambda: len(server.received) == 2, 10, 'two messages handed on')
    assert server.received == ['{"control": "estop"}', 'garbage']


def test_a_latched_message_goes_to_every_client_and_to_each_new_one_after_the_scene(server):
    from websockets.sync.client import connect
    from catheter_harness.waiting import wait_until
    url = f'ws://127.0.0.1:{server.port}/ws?token=a-long-secret'
    server.latch({'type': 'planning', 'status': 'planning'})
    with connect(url, proxy=None, open_timeout=10) as early:
        assert json.loads(early.recv(timeout=10)) == {'type': 'scene'}
        assert json.loads(early.recv(timeout=10)) == {'type': 'planning', 'status': 'planning'}
        wait_until(lambda: server.clients, 10, 'the client to be registered')
        server.latch({'type': 'planning', 'status': 'planned'})
        assert json.loads(early.recv(timeout=10)) == {'type': 'planning', 'status': 'planned'}
    with connect(url, proxy=None, open_timeout=10) as late:
        assert json.loads(late.recv(timeout=10)) == {'type': 'scene'}
        assert json.loads(late.recv(timeout=10)) == {'type': 'planning', 'status': 'planned'}   # the newest only


def test_a_taken_port_fails_at_start(server, tmp_path):
    other = ConsoleServer('127.0.0.1', server.port, '', {}, None, lambda text: None)
    with pytest.raises(OSError):
        other.start()


def test_the_page_has_every_controls_stable_id():
    from catheter_console.server import WEB
    page = (WEB / 'index.html').read_text()
    for control in controls.CONTROLS:
        if control != controls.CANNULATE:
            assert f'id="{control}"' in page
    script = (WEB / 'console.js').read_text()
    assert 'button.id = `cannulate_${name}`' in script


def test_the_three_js_files_served_are_those_setup_installs():
    served = {path.removeprefix('/three/') for path in static_files('three') if path.startswith('/three/')}
    assert served and served <= set(bootstrap.THREE_FILES)

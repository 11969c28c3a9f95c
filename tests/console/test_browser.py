"""The console in a real browser: headless Chromium beside a running graph.

One graph for the module (sim_node's kinematic backend, kinematics_node
and catheter_console on a free port with a token; the test's probe stands
in for task_node), one browser: the page draws the catheter and the lumen
(pixels of their colours where they project), a state change shows within
1 s, the ``estop`` button e-stops sim_node, the page acts on a click only,
a wrong token is refused. One more graph, on the physics backend, for the
physical backbone; and a console alone on a curved scene with a sac and a
fenestrated graft, for the curved lumens, the graft and its fenestrations; and a console beside
navigator_node on the aneurysm map, for the planning panel; and a console over HTTPS with a throwaway
site CA's certificate, which a Chromium that trusts that certificate's key alone shows live over wss
(and one that does not is refused). No display: Chromium renders WebGL on SwiftShader.
Needs Debian's chromium (tools/install_test_packages.sh installs it).
"""

import base64
import hashlib
import io
import json
import time

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from PIL import Image
from std_srvs.srv import SetBool, Trigger

from catheter_common.qos import DIAGNOSTICS_QOS, STATE_QOS
from catheter_console.views import BACKGROUND, CATHETER, FENESTRATION, LUMEN, hex_rgb, project
from catheter_harness.browser import Browser, chromium_path
from catheter_msgs.msg import TaskProgress
from catheter_bringup.graph import console_url
from catheter_link.certs import make_site
from catheter_navigation.vessel_map import load_scene
from tests.console.curved_scene import BOW_X, SAC, aorta_point, curved_scene, curved_scene_dict
from tests.harness import DomainAllocator, Graph, Probe

pytestmark = [pytest.mark.processes,
              pytest.mark.skipif(chromium_path() is None,
                                 reason='no chromium: apt-get install chromium (tools/install_test_packages.sh)')]

TOKEN = 'console-test-token'   # the URL the console logs never holds it: each test adds it
SHOW_WITHIN = 1.0   # s: the console's bound from a state change to the page


class Setup:
    """A graph in a domain of its own, its probe, the console's URL and a browser."""

    def __init__(self, tmp, handle_params):
        self.domain, self.lock = DomainAllocator().acquire()
        self.graph = Graph(self.domain, tmp)
        self.probe = self.browser = None
        try:
            self.graph.start('sim_node', params=handle_params)
            self.graph.start('kinematics_node')
            self.console = self.graph.start('catheter_console', args=['--port', '0', '--token', TOKEN],
                                            params={'scene': 'cranial_phantom'})
            self.url = console_url(self.graph, self.console, timeout=60.0) + f'?token={TOKEN}'
            self.probe = Probe(self.domain, self.graph)
            self.diagnostics = self.probe.collect('diagnostics', DiagnosticArray, DIAGNOSTICS_QOS)
            self.browser = Browser()
        except BaseException:
            self.close()
            raise

    def open_console(self):
        assert self.browser.open(self.url) == 200
        self.browser.wait_for('window.consoleScene && Number(document.body.dataset.rendered) > 1', 30,
                              'the page to draw its scene')

    def handle_state(self, timeout=10.0):
        """sim_node's own word on its state, from its diagnostics."""
        def state():
            for message in reversed(self.diagnostics.messages):
                for status in message.status:
                    if status.name == 'sim_node: axes':
                        return {v.key: v.value for v in status.values}.get('state')
            return None
        return state()

    def close(self):
        if self.browser is not None:
            self.browser.close()
        if self.probe is not None:
            self.probe.close()
        self.graph.close()
        self.lock.close()


@pytest.fixture(scope='module')
def setup(tmp_path_factory):
    setup = Setup(tmp_path_factory.mktemp('console_graph'), {'backend': 'kinematic'})
    yield setup
    setup.close()


def near(image, x, y, colour, radius=3, tolerance=40):
    """Whether a pixel within ``radius`` px of (x, y) is within ``tolerance`` of ``colour`` (RGB)."""
    pixels = np.asarray(image.convert('RGB'), dtype=int)
    x0, x1 = max(0, int(x) - radius), min(pixels.shape[1], int(x) + radius + 1)
    y0, y1 = max(0, int(y) - radius), min(pixels.shape[0], int(y) + radius + 1)
    patch = pixels[y0:y1, x0:x1].reshape(-1, 3)
    return patch.size > 0 and bool(np.any(np.abs(patch - np.array(colour)).max(axis=1) <= tolerance))


def lumen_like(image, x, y, radius=2):
    """A translucent lumen over the background: bluish, brighter than the background."""
    pixels = np.asarray(image.convert('RGB'), dtype=int)
    patch = pixels[max(0, int(y) - radius):int(y) + radius + 1, max(0, int(x) - radius):int(x) + radius + 1]
    patch = patch.reshape(-1, 3)
    background = hex_rgb(BACKGROUND)
    return bool(np.any((patch[:, 2] - patch[:, 0] >= 35) & (patch[:, 2] >= background[2] + 35)))


def along(rows, share):
    """The point ``share`` of the way along a drawn centreline [[x, y, z, r], ...], m."""
    points = np.array(rows)[:, :3]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return np.array([np.interp(share * arc[-1], arc, points[:, k]) for k in range(3)])


def check_drawn(browser, view_name):
    """The catheter's points and a branch's axis, projected into a view, are of their colours there."""
    scene = browser.evaluate('window.consoleScene')
    catheter = browser.evaluate('window.consoleState.catheter')
    image = Image.open(io.BytesIO(browser.screenshot(f'view_{view_name}')))
    width, height = browser.rect(f'view_{view_name}')[2:]
    assert image.size == (round(width), round(height))
    view = scene['views'][view_name]
    pixels = [project(p, view, width, height) for p in catheter['points'][:-1]]   # the tip's sphere: the last
    inside = [(x, y) for x, y in pixels if 0 <= x < width and 0 <= y < height]   # the shaft leaves the view
    assert len(inside) >= 0.5 * len(pixels), (view_name, pixels)
    hits = [near(image, x, y, hex_rgb(CATHETER)) for x, y in inside]
    assert sum(hits) >= 0.8 * len(inside), (view_name, hits)
    branch = scene['scene']['branches'][0]
    assert lumen_like(image, *project(along(branch['centreline'], 0.8), view, width, height)), (view_name, branch)
    assert hex_rgb(LUMEN) != hex_rgb(CATHETER)
    return image


def test_a_wrong_token_is_refused(setup):
    base = setup.url.split('?')[0]
    assert setup.browser.open(base + '?token=not-the-token') == 403
    assert 'refused' in setup.browser.evaluate('document.body.innerText')
    assert setup.browser.open(base) == 403
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect
    with pytest.raises(InvalidStatus, match='403'):
        connect(base.replace('http', 'ws') + 'ws?token=not-the-token', proxy=None, open_timeout=10)


def test_the_page_draws_the_catheter_and_the_lumen_in_both_projections(setup):
    setup.open_console()
    setup.browser.wait_for("document.body.dataset.catheter === 'model'", 20, "the model's shape")
    for view in ('front', 'side'):
        check_drawn(setup.browser, view)
    three_d = np.asarray(Image.open(io.BytesIO(setup.browser.screenshot('view_3d'))).convert('RGB'))
    assert len(np.unique(three_d.reshape(-1, 3), axis=0)) > 3   # the 3D view draws too
    assert setup.browser.evaluate("document.getElementById('keymap').textContent").count('e-stop') == 1
    # no navigator_node in this graph: the planning panel says so
    assert setup.browser.evaluate("document.getElementById('planning_status').dataset.status") == 'no planner'


def test_the_page_acts_on_a_click_only_and_its_estop_stops_sim_node(setup):
    setup.open_console()
    setup.probe.call(SetBool, 'enable', SetBool.Request(data=True))
    setup.probe.wait_until(lambda: setup.handle_state() == 'enabled', 10, 'sim_node enabled')
    setup.probe.spin_for(1.0)   # the page is live a while: it calls nothing by itself
    assert 'a click on the console' not in setup.console.output()
    assert setup.handle_state() == 'enabled'

    setup.browser.click('estop')
    setup.probe.wait_until(lambda: setup.handle_state() == 'estop', 10, "sim_node's state: estop")
    setup.browser.wait_for("document.getElementById('handle').dataset.state === 'estop'", 5)
    assert 'estop: e-stop' in setup.browser.evaluate("document.getElementById('control_result').textContent")

    setup.browser.click('enable')
    setup.probe.wait_until(lambda: setup.handle_state() == 'enabled', 10, "sim_node's state: enabled")
    setup.browser.click('cannulate_left_renal')   # no navigator_node in this graph: the page says so
    setup.browser.wait_for("document.getElementById('control_result').textContent.includes('no cannulate')", 5)


def test_a_state_change_shows_within_a_second(setup):
    setup.open_console()
    browser = setup.browser
    setup.probe.call(SetBool, 'enable', SetBool.Request(data=True))
    browser.wait_for("document.getElementById('handle').dataset.state === 'enabled'", 10)
    setup.probe.call(Trigger, 'estop')   # as the keyboard's space bar does
    start = time.monotonic()
    browser.wait_for("document.getElementById('handle').dataset.state === 'estop'", 5)
    estop_shown = time.monotonic() - start

    publisher = setup.probe.node.create_publisher(TaskProgress, 'task_progress', STATE_QOS)
    targets = browser.evaluate('window.consoleScene.scene.targets.map(t => t.name)')
    progress = TaskProgress(scene='cranial_phantom', targets=targets, reached=[False] * len(targets),
                            reached_after=[0.0] * len(targets), max_wall_force=[0.0] * len(targets),
                            max_penetration=[0.0] * len(targets))
    publisher.publish(progress)
    browser.wait_for(f"document.getElementById('target_{targets[0]}').dataset.reached === 'false'", 10)
    progress.reached = [True] + [False] * (len(targets) - 1)
    progress.reached_after = [12.5] + [0.0] * (len(targets) - 1)
    publisher.publish(progress)
    start = time.monotonic()
    browser.wait_for(f"document.getElementById('target_{targets[0]}').dataset.reached === 'true'", 5)
    reached_shown = time.monotonic() - start
    print(f'e-stop shown after {estop_shown:.3f} s, a target reached after {reached_shown:.3f} s')
    assert estop_shown < SHOW_WITHIN and reached_shown < SHOW_WITHIN
    setup.probe.call(SetBool, 'enable', SetBool.Request(data=True))


def test_bad_messages_from_a_page_move_nothing_and_are_reported(setup):
    from websockets.sync.client import connect
    base = setup.url.split('?')[0].replace('http', 'ws')
    setup.probe.call(SetBool, 'enable', SetBool.Request(data=True))
    with connect(f'{base}ws?token={TOKEN}', proxy=None, open_timeout=10) as client:
        assert json.loads(client.recv(timeout=10))['type'] == 'scene'
        for bad in ['not json', '{"control": "launch"}', '{"control": "cannulate", "target": "heart"}', '[]']:
            client.send(bad)

    def refused():
        for message in setup.diagnostics.messages:
            for status in message.status:
                if status.name == 'catheter_console: input websocket' and status.level == b'\x01':
                    return status
        return None
    status = setup.probe.wait_until(refused, 10, "the console's WARN on the page's bad input")
    assert 'refused' in status.message
    setup.probe.spin_for(0.5)
    setup.graph.check_alive()
    assert setup.handle_state() == 'enabled'


def test_the_physical_backbone_on_the_physics_backend(tmp_path):
    setup = Setup(tmp_path, {'backend': 'mujoco', 'scene': 'cranial_phantom'})
    try:
        setup.open_console()
        setup.browser.wait_for("document.body.dataset.catheter === 'backbone'", 60, 'the physical backbone')
        assert setup.browser.evaluate('window.consoleState.catheter.tip_source') == 'tip_pose'
        for view in ('front', 'side'):
            check_drawn(setup.browser, view)
        force = setup.browser.evaluate('window.consoleState.force')
        assert force['threshold'] == 1.0 and force['now'] >= 0.0
    finally:
        setup.close()


def drawn_mask(image):
    """The pixels something is drawn on: off the background."""
    pixels = np.asarray(image.convert('RGB'), dtype=int)
    return np.abs(pixels - np.array(hex_rgb(BACKGROUND))).max(axis=2) > 12


@pytest.mark.parametrize('access', ['', 'aorta'])
def test_a_curved_scene_its_sac_its_graft_and_the_fenestrations_are_drawn_where_they_are(tmp_path, access):
    # from above (access aorta) catheter_base's z runs caudally: the views still show the patient upright
    frame = curved_scene(access=access or None).to_file_frame

    def base(p):   # a point of the scene file's frame in catheter_base
        return frame[:3, :3].T @ (np.asarray(p, dtype=float) - frame[:3, 3])

    path = tmp_path / 'scene_curved_test.yaml'
    path.write_text(yaml.safe_dump(curved_scene_dict()))
    domain, lock = DomainAllocator().acquire()
    graph = Graph(domain, tmp_path)
    browser = None
    try:
        console = graph.start('catheter_console', args=['--port', '0', '--token', TOKEN], params={'scene': str(path), 'access': access})
        url = console_url(graph, console, timeout=60.0) + f'?token={TOKEN}'
        browser = Browser()
        assert browser.open(url) == 200
        browser.wait_for('window.consoleScene && Number(document.body.dataset.rendered) > 1', 30, 'the page to draw')
        message = browser.evaluate('window.consoleScene')
        shapes = message['scene']
        low, high = np.array(shapes['bounds'][0]), np.array(shapes['bounds'][1])   # along the patient's axes
        corners = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])])
        corners = corners @ np.array(shapes['axes'])   # in catheter_base
        for view_name in ('front', 'side'):
            image = Image.open(io.BytesIO(browser.screenshot(f'view_{view_name}')))
            width, height = browser.rect(f'view_{view_name}')[2:]
            view = message['views'][view_name]
            pixel = lambda p: project(p, view, width, height)   # noqa: E731
            # the drawing's bounds: what is drawn fills the scene's projected bounds, and no more
            ys, xs = np.nonzero(drawn_mask(image))
            box = np.array([pixel(c) for c in corners])
            drawn = np.array([[xs.min(), ys.min()], [xs.max() + 1, ys.max() + 1]])
            assert np.all(np.abs(drawn - [box.min(axis=0), box.max(axis=0)]) <= 4), (view_name, drawn, box)
            # the aorta along its curve
            aorta, = shapes['vessels']
            for share in np.linspace(0.05, 0.95, 10):
                assert lumen_like(image, *pixel(along(aorta['centreline'], share))), (view_name, share)
            for f in shapes['grafts'][0]['fenestrations']:   # a ring over the walls at each fenestration
                assert near(image, *pixel(f['centre']), hex_rgb(FENESTRATION), radius=4, tolerance=10), (view_name, f)
        # front view: the bow is drawn, not the chord; the sac as wide as it is; the graft distinct inside it
        image = Image.open(io.BytesIO(browser.screenshot('view_front')))
        width, height = browser.rect('view_front')[2:]
        view = message['views']['front']
        pixel = lambda p: project(p, view, width, height)   # noqa: E731
        chord_middle = np.array([0.0, 0.0, 0.15])
        point, radius = aorta_point(0.15)
        assert point[0] - chord_middle[0] > radius + 0.005 > 0.0 and BOW_X > radius
        x, y = pixel(base(chord_middle))
        assert not drawn_mask(image)[round(y), round(x)]
        # upright: the aorta's proximal end above its distal end
        assert pixel(base(aorta_point(0.3)[0]))[1] < pixel(base(aorta_point(0.0)[0]))[1]
        widest = (SAC[0] + SAC[1]) / 2
        centre, radius = aorta_point(widest)
        row = drawn_mask(image)[round(pixel(base(centre))[1])]
        m_per_px = 2 * view['half_height'] / height
        left, right = pixel(base(np.array(centre) - [radius, 0, 0]))[0], pixel(base(np.array(centre) + [radius, 0, 0]))[0]
        assert abs((np.flatnonzero(row).max() + 1 - np.flatnonzero(row).min()) * m_per_px - 2 * radius) <= 3 * m_per_px
        assert row[round((left + right) / 2)] and not row[round(left) - 3] and not row[round(right) + 3]
        pixels = np.asarray(image.convert('RGB'), dtype=int)
        in_graft = pixel(base(aorta_point(widest)[0]))
        in_sac_only = pixel(base(np.array(centre) + [(0.0095 + radius) / 2, 0, 0]))
        sac_red = pixels[round(in_sac_only[1]), round(in_sac_only[0])][0]
        graft_red = pixels[round(in_graft[1]) - 2:round(in_graft[1]) + 3, round(in_graft[0])][:, 0].min()
        assert lumen_like(image, *in_sac_only) and graft_red >= sac_red + 25, (graft_red, sac_red)
        three_d = Image.open(io.BytesIO(browser.screenshot('view_3d')))
        assert near(three_d, *np.array(three_d.size) / 2, hex_rgb(FENESTRATION), radius=max(three_d.size), tolerance=10)
    finally:
        if browser is not None:
            browser.close()
        graph.close()
        lock.close()


PLANNED_WITHIN = 120.0   # s: the navigator plans aaa's 10 verdicts on its first call (5 s alone, 2 tests at a time)


def test_the_planning_panel_shows_the_navigators_verdicts_and_replans_on_a_click(tmp_path):
    domain, lock = DomainAllocator().acquire()
    graph = Graph(domain, tmp_path)
    browser = None
    try:
        console = graph.start('catheter_console', args=['--port', '0', '--token', TOKEN], params={'scene': 'aaa'})
        url = console_url(graph, console, timeout=60.0) + f'?token={TOKEN}'
        browser = Browser()
        assert browser.open(url) == 200
        browser.wait_for('window.consoleScene && window.consolePlanning', 30, 'the page and its planning panel')
        status = "document.getElementById('planning_status').dataset.status"
        assert browser.evaluate(status) == 'no planner'
        assert browser.evaluate("document.querySelectorAll('#planning tbody tr').length") == 0

        graph.start('navigator_node', params={'scene': 'aaa'})   # the console asks it once it is up
        browser.wait_for(f"{status} === 'planned'", PLANNED_WITHIN, "the navigator's verdicts")
        scene = load_scene('aaa')
        targets = [b.name for b in scene.branches if b.target]
        rows = browser.evaluate("[...document.querySelectorAll('#planning tbody tr')].map(r => ({id: r.id, "
                                "reachable: r.dataset.reachable, recommended: r.dataset.recommended, title: r.title, "
                                "cells: [...r.cells].map(c => c.textContent)}))")
        assert sorted(r['id'] for r in rows) == sorted(f'plan_{t}_{a}' for t in targets for a in ('left_iliac', 'aorta'))
        for row in rows:
            from_groin = row['id'].endswith('_left_iliac')
            assert row['reachable'] == ('false' if from_groin else 'true'), row
            assert row['recommended'] == ('false' if from_groin else 'true'), row   # one per target: from above
            if from_groin:   # the reason on hover and in the row
                assert 'is out of reach' in row['title'] and 'turn' in row['cells'][3], row
            else:
                assert 'recommended' in row['cells'][6] and 'from above' in row['cells'][3], row
        assert browser.evaluate("document.getElementById('planning').dataset.answers") == '1'
        assert 'a click on the console' not in console.output()   # asked by itself, once

        browser.click('replan')
        browser.wait_for("document.getElementById('planning').dataset.answers === '2'", 20, 'the answer to re-plan')
        assert browser.evaluate(status) == 'planned'
        assert 'replan: asked plan_cannulation again' in browser.evaluate(
            "document.getElementById('control_result').textContent")
        graph.check_alive()
    finally:
        if browser is not None:
            browser.close()
        graph.close()
        lock.close()


def spki_hash(certificate_file):
    """Chromium's --ignore-certificate-errors-spki-list entry of a certificate: base64 of its key's SHA-256."""
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization
    key = x509.load_pem_x509_certificate(certificate_file.read_bytes()).public_key()
    der = key.public_bytes(serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo)
    return base64.b64encode(hashlib.sha256(der).digest()).decode()


def test_the_page_over_https_is_live_in_a_browser_that_trusts_that_certificate_alone(tmp_path):
    """A throwaway site CA's certificate for 127.0.0.1; Chromium trusts its key alone (not the CA, not every
    certificate), and a Chromium that does not is refused it. Live: the websocket, wss, keeps sending."""
    console_files = make_site(tmp_path / 'site', {'console': ['127.0.0.1']}).hosts['console']
    tls = {'tls_certificate': str(console_files.certificate), 'tls_key': str(console_files.key),
           'tls_ca': str(console_files.ca)}
    domain, lock = DomainAllocator().acquire()
    graph = Graph(domain, tmp_path)
    browser = None
    try:
        console = graph.start('catheter_console', args=['--port', '0', '--token', TOKEN], params=tls)
        url = console_url(graph, console, timeout=60.0) + f'?token={TOKEN}'
        assert url.startswith('https://127.0.0.1:'), url
        with Browser(width=800, height=600) as untrusting:
            navigation = untrusting.call('Page.navigate', url=url)
            assert 'ERR_CERT_AUTHORITY_INVALID' in navigation.get('errorText', ''), navigation
        browser = Browser(flags=(f'--ignore-certificate-errors-spki-list={spki_hash(console_files.certificate)}',))
        assert browser.open(url) == 200
        browser.wait_for('window.consoleScene && Number(document.body.dataset.rendered) > 1', 30,
                         'the page to draw its scene')
        assert browser.evaluate("document.getElementById('connection').textContent") == 'live'
        assert browser.evaluate('location.protocol') == 'https:'
        assert browser.evaluate('location.href') == url.split('?')[0]   # the token off the address bar, once in
        seq = int(browser.wait_for('document.body.dataset.seq', 10, 'a first snapshot'))
        browser.wait_for(f'Number(document.body.dataset.seq) >= {seq + 10}', 10, 'ten more snapshots over wss')
        assert browser.open(url.split('?')[0]) == 200   # the Secure cookie alone, page and websocket
        browser.wait_for("document.getElementById('connection').textContent === 'live' && document.body.dataset.seq",
                         30, 'the page live again on its cookie')
        assert TOKEN not in console.output()
        graph.check_alive()
    finally:
        if browser is not None:
            browser.close()
        graph.close()
        lock.close()

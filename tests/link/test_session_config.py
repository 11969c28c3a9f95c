"""catheter_link.session_config without ROS or a session: the access control of each side, the Zenoh
settings, the refusals of bad settings and of a lab's file, and the configuration Zenoh is handed.

The access control is read the way Zenoh applies it to a message between two peers: the subjects
the peer's certificate common name belongs to, the policies naming those subjects, and a rule of
theirs whose messages, flow and key expressions match (a key matches a rule's key expression when
that expression includes it); no match is the default, deny.
"""

import json
import math
import re

import pytest
import zenoh
from hypothesis import given, strategies as st

from catheter_link import session_config
from catheter_link.contract import ACTION, COMMAND_TOPICS, SERVICES, STATE_TOPICS, TOPICS, heartbeat_key
from catheter_link.session_config import (LEASE_MS, LinkSettings, access_control, check_settings,
                                          heartbeat_timeout, refuse_weakening, session_settings, verify_session,
                                          zenoh_config)

ROBOT_ENDPOINT = 'tls/10.0.0.2:7447'
MESSAGES = ('put', 'delete', 'declare_subscriber', 'query', 'declare_queryable', 'reply', 'liveliness_token',
            'declare_liveliness_subscriber', 'liveliness_query')
FLOWS = ('ingress', 'egress')

# every key of the allowlist, by what it is, and keys outside it
KEYS = {
    'commands': [t.key for t in COMMAND_TOPICS],
    'state': [t.key for t in STATE_TOPICS],
    'services': [s.key for s in SERVICES],
    'operator_heartbeat': [heartbeat_key('operator')],
    'robot_heartbeat': [heartbeat_key('robot')],
    'viewer_heartbeat': [heartbeat_key('viewer')],
    'outside': ['catheter/other', 'catheter/commands/tip_velocity', 'rt/tip_velocity', 'tip_velocity',
                f'@/{"0" * 32}/peer', 'catheter/heartbeat/outsider'],
}


def settings(role='robot', **changed):
    fields = dict(role=role, endpoint=ROBOT_ENDPOINT, tls_ca='/tls/ca.crt', tls_certificate=f'/tls/{role}.crt',
                  tls_key=f'/tls/{role}.key', robot_name='robot', operator_names=('operator', 'operator-2'),
                  viewer_names=('viewer',))
    return LinkSettings(**{**fields, **changed})


def allowed(acl, common_name, message, flow, key):
    """Whether ``acl`` lets ``message`` on ``key`` cross, ``flow`` to or from the peer named ``common_name``."""
    if not acl['enabled']:
        return True
    subjects = {s['id'] for s in acl['subjects'] if common_name in s['cert_common_names']}
    rules = {r['id']: r for r in acl['rules']}
    for policy in acl['policies']:
        if not subjects & set(policy['subjects']):
            continue
        for rule in (rules[r] for r in policy['rules']):
            if (message in rule['messages'] and flow in rule['flows']
                    and any(zenoh.KeyExpr(k).includes(zenoh.KeyExpr(key)) for k in rule['key_exprs'])):
                return rule['permission'] == 'allow'
    return acl['default_permission'] == 'allow'


def rights(acl, common_name):
    """{(message, flow): the kinds of KEYS allowed, each only if every key of that kind is}."""
    table = {}
    for message in MESSAGES:
        for flow in FLOWS:
            kinds = set()
            for kind, keys in KEYS.items():
                verdicts = {allowed(acl, common_name, message, flow, key) for key in keys}
                assert len(verdicts) == 1, f'{common_name}: {message} {flow} on only some {kind} keys'
                if verdicts == {True}:
                    kinds.add(kind)
            if kinds:
                table[message, flow] = kinds
    return table


# --- the access control of each side ---------------------------------------------------------------

ROBOT_SIDE_OPERATOR = {
    ('put', 'ingress'): {'commands', 'operator_heartbeat'},        # it steers, and says it is there
    ('query', 'ingress'): {'services'},                            # the handle's services and the action
    ('declare_subscriber', 'ingress'): {'state', 'robot_heartbeat'},
    ('put', 'egress'): {'state', 'robot_heartbeat'},
    ('reply', 'egress'): {'services'},
    ('declare_subscriber', 'egress'): {'commands', 'operator_heartbeat'},   # where its commands go
    ('declare_queryable', 'egress'): {'services'},
}
ROBOT_SIDE_VIEWER = {
    ('declare_subscriber', 'ingress'): {'state', 'robot_heartbeat'},
    ('put', 'egress'): {'state', 'robot_heartbeat'},
}
OPERATOR_SIDE_ROBOT = {
    ('put', 'ingress'): {'state', 'robot_heartbeat'},
    ('reply', 'ingress'): {'services'},
    ('declare_subscriber', 'ingress'): {'commands', 'operator_heartbeat'},
    ('declare_queryable', 'ingress'): {'services'},
    ('put', 'egress'): {'commands', 'operator_heartbeat'},
    ('query', 'egress'): {'services'},
    ('declare_subscriber', 'egress'): {'state', 'robot_heartbeat'},
}
VIEWER_SIDE_ROBOT = {
    ('put', 'ingress'): {'state', 'robot_heartbeat'},
    ('declare_subscriber', 'egress'): {'state', 'robot_heartbeat'},
}


@pytest.mark.parametrize('name', ['operator', 'operator-2'])
def test_the_robot_lets_an_operator_put_only_commands_and_its_heartbeat_and_query_only_services(name):
    assert rights(access_control(settings('robot')), name) == ROBOT_SIDE_OPERATOR


def test_the_robot_lets_a_viewer_only_subscribe_to_the_state():
    assert rights(access_control(settings('robot')), 'viewer') == ROBOT_SIDE_VIEWER


def test_the_operator_takes_the_state_only_from_the_robot_and_sends_it_only_commands_and_queries():
    assert rights(access_control(settings('operator')), 'robot') == OPERATOR_SIDE_ROBOT


def test_a_viewer_only_watches_the_robot():
    assert rights(access_control(settings('viewer')), 'robot') == VIEWER_SIDE_ROBOT


@pytest.mark.parametrize('role, name', [
    ('robot', 'robot'),          # the robot's own name gives a peer nothing on the robot
    ('robot', 'outsider'),       # signed by the site CA, named nowhere
    ('robot', 'Operator'),       # names are exact
    ('robot', ''),
    ('operator', 'operator'),    # another operator host is not the robot
    ('operator', 'viewer'),
    ('operator', 'outsider'),
    ('viewer', 'operator'),
])
def test_a_name_the_side_does_not_list_gets_nothing(role, name):
    assert rights(access_control(settings(role)), name) == {}


def test_without_viewer_names_the_robot_has_no_viewer_subject():
    acl = access_control(settings('robot', viewer_names=()))
    assert [s['id'] for s in acl['subjects']] == ['operators']
    assert rights(acl, 'viewer') == {}
    assert rights(acl, 'operator') == ROBOT_SIDE_OPERATOR


@pytest.mark.parametrize('role', ['robot', 'operator', 'viewer'])
def test_default_deny_subjects_by_common_name_over_tls_only(role):
    acl = access_control(settings(role))
    assert acl['enabled'] is True and acl['default_permission'] == 'deny'
    for subject in acl['subjects']:
        # nothing else (an interface, a user name) could let a peer in without its certificate
        assert set(subject) == {'id', 'cert_common_names', 'link_protocols'}
        assert subject['link_protocols'] == ['tls']
        assert subject['cert_common_names']
    for rule in acl['rules']:
        assert rule['permission'] == 'allow' and len(rule['flows']) == 1
    ids = {r['id'] for r in acl['rules']}
    subjects = {s['id'] for s in acl['subjects']}
    for policy in acl['policies']:
        assert set(policy['rules']) <= ids and set(policy['subjects']) <= subjects
    assert {r for p in acl['policies'] for r in p['rules']} == ids   # no rule left unused


def test_the_subjects_are_the_names_in_the_settings():
    robot = access_control(settings('robot', operator_names=('alice', 'bob'), viewer_names=('carol',)))
    assert {s['id']: s['cert_common_names'] for s in robot['subjects']} == {
        'operators': ['alice', 'bob'], 'viewers': ['carol']}
    operator = access_control(settings('operator', robot_name='robot-7'))
    assert [s['cert_common_names'] for s in operator['subjects']] == [['robot-7']]
    assert rights(operator, 'robot-7') == OPERATOR_SIDE_ROBOT and rights(operator, 'robot') == {}


def test_every_key_of_the_allowlist_is_under_one_prefix_of_its_direction():
    # a rule names a prefix: a topic under the wrong one would cross the wrong way
    for topic in TOPICS:
        prefix = 'catheter/command/' if topic.to_robot else 'catheter/state/'
        assert topic.key.startswith(prefix) and '*' not in topic.key and '$' not in topic.key, topic
    for service in SERVICES:
        assert service.key.startswith('catheter/service/'), service
    keys = [t.key for t in TOPICS] + [s.key for s in SERVICES]
    assert len(set(keys)) == len(keys)
    for key in keys:
        zenoh.KeyExpr(key)   # each a valid key expression (an invalid one raises)


def test_the_allowlist_is_well_formed_and_carries_the_whole_action():
    for entry in TOPICS + SERVICES:
        assert not entry.name.startswith('/'), entry        # relative: link_node's namespace applies
        assert re.fullmatch(r'\w+/(msg|srv|action)/\w+(:\w+)?', entry.type), entry
    assert all(t.rate is None or t.rate > 0 for t in TOPICS)
    assert all(s.timeout > 0 for s in SERVICES)
    # an ActionClient on the operator's host needs all five of the action's parts
    parts = {t.name for t in STATE_TOPICS} | {s.name for s in SERVICES}
    for part in ('feedback', 'status', 'send_goal', 'cancel_goal', 'get_result'):
        assert f'{ACTION}/_action/{part}' in parts, part
    # the commands are the only topics that go to the robot
    assert {t.name for t in COMMAND_TOPICS} == {'tip_velocity', 'bend_velocity', 'supervision'}


# --- the session's settings ------------------------------------------------------------------------

@pytest.mark.parametrize('role', ['robot', 'operator', 'viewer'])
def test_peers_without_scouting_over_mutual_tls(role):
    keys = session_settings(settings(role))
    assert keys['mode'] == 'peer'
    assert keys['scouting/multicast/enabled'] is False and keys['scouting/gossip/enabled'] is False
    assert keys['transport/link/protocols'] == ['tls']
    tls = keys['transport/link/tls']
    assert tls['enable_mtls'] is True and tls['verify_name_on_connect'] is True
    assert tls['root_ca_certificate'] == '/tls/ca.crt'
    assert tls['close_link_on_expiration'] is True
    assert keys['transport/link/tx/lease'] == LEASE_MS
    assert keys['transport/link/tx/keep_alive'] == session_config.KEEP_ALIVES_PER_LEASE
    assert keys['access_control'] == access_control(settings(role))


def test_the_robot_listens_with_its_certificate_as_a_server():
    keys = session_settings(settings('robot'))
    assert keys['listen/endpoints'] == [ROBOT_ENDPOINT] and keys['connect/endpoints'] == []
    tls = keys['transport/link/tls']
    assert (tls['listen_certificate'], tls['listen_private_key']) == ('/tls/robot.crt', '/tls/robot.key')
    assert 'connect_certificate' not in tls and 'connect_private_key' not in tls


@pytest.mark.parametrize('role', ['operator', 'viewer'])
def test_the_others_connect_and_keep_trying(role):
    keys = session_settings(settings(role))
    assert keys['connect/endpoints'] == [ROBOT_ENDPOINT] and keys['listen/endpoints'] == []
    tls = keys['transport/link/tls']
    assert (tls['connect_certificate'], tls['connect_private_key']) == (f'/tls/{role}.crt', f'/tls/{role}.key')
    assert 'listen_certificate' not in tls and 'listen_private_key' not in tls
    # open() returns at once and the operator's side retries for as long as it runs
    assert keys['connect/timeout_ms'] == -1 and keys['connect/exit_on_failure'] is False
    retry = keys['connect/retry']
    assert (retry['period_init_ms'], retry['period_max_ms']) == session_config.RETRY_MS


# --- check_settings ------------------------------------------------------------------------------

@pytest.mark.parametrize('role', ['robot', 'operator', 'viewer'])
def test_good_settings_pass(role):
    check_settings(settings(role))


def test_the_robot_may_listen_on_every_address():
    check_settings(settings('robot', endpoint='tls/0.0.0.0:7447'))
    check_settings(settings('robot', endpoint='tls/[::]:7447'))
    check_settings(settings('operator', endpoint='tls/[fd00::2]:7447'))
    check_settings(settings('operator', endpoint='tls/robot.lan:1'))


@pytest.mark.parametrize('changed, setting, words', [
    ({'role': 'pilot'}, 'role', 'is not one of robot, operator, viewer'),
    ({'role': ''}, 'role', 'is not one of'),
    ({'endpoint': 'tcp/10.0.0.2:7447'}, 'endpoint', 'the link runs over TLS with mutual authentication only'),
    ({'endpoint': 'quic/10.0.0.2:7447'}, 'endpoint', 'TLS'),
    ({'endpoint': '10.0.0.2:7447'}, 'endpoint', 'is not tls/<address>:<port>'),
    ({'endpoint': ''}, 'endpoint', 'is not tls/'),
    ({'endpoint': 'tls/10.0.0.2'}, 'endpoint', 'is not tls/<address>:<port>'),
    ({'endpoint': 'tls/:7447'}, 'endpoint', 'is not tls/<address>:<port>'),
    ({'endpoint': 'tls/10.0.0.2:0'}, 'endpoint', 'is not tls/<address>:<port>'),
    ({'endpoint': 'tls/10.0.0.2:65536'}, 'endpoint', 'is not tls/<address>:<port>'),
    ({'endpoint': 'tls/10.0.0.2:-1'}, 'endpoint', 'is not tls/<address>:<port>'),
    ({'endpoint': 'tls/10.0.0.2:7447#iface=eth0'}, 'endpoint', 'is not tls/<address>:<port>'),
    ({'endpoint': 'tls/10.0.0.2:\u00b2'}, 'endpoint', 'is not tls/<address>:<port>'),    # superscript two
    ({'endpoint': 'tls/10.0.0.2:\u0663'}, 'endpoint', 'is not tls/<address>:<port>'),    # Arabic-Indic three
    ({'tls_ca': ''}, 'tls_ca', 'not set'),
    ({'tls_certificate': ''}, 'tls_certificate', 'not set'),
    ({'tls_key': ''}, 'tls_key', 'not set'),
    ({'robot_name': ''}, 'robot_name', 'is not a certificate common name'),
    ({'robot_name': 'robot*'}, 'robot_name', 'is not a certificate common name'),
    ({'operator_names': ('operator', 'op$1')}, 'operator_names', 'is not a certificate common name'),
    ({'operator_names': ('',)}, 'operator_names', 'is not a certificate common name'),
    ({'viewer_names': ('v#a',)}, 'viewer_names', 'is not a certificate common name'),
    ({'viewer_names': ('who?',)}, 'viewer_names', 'is not a certificate common name'),
    ({'operator_names': ()}, 'operator_names', 'empty: no one could steer'),
    ({'viewer_names': ('operator',)}, 'viewer_names', "['operator'] also in operator_names"),
    ({'operator_names': ('operator', 'robot')}, 'operator_names', "'robot' is robot_name"),
    ({'viewer_names': ('robot',)}, 'viewer_names', "'robot' is robot_name"),
])
def test_each_bad_setting_is_refused_by_name(changed, setting, words):
    with pytest.raises(ValueError) as refused:
        check_settings(settings(**{'role': 'robot', **changed}))
    assert str(refused.value).startswith(f'{setting}: ') and words in str(refused.value)


@pytest.mark.parametrize('role', ['operator', 'viewer'])
@pytest.mark.parametrize('endpoint', ['tls/0.0.0.0:7447', 'tls/[::]:7447'])
def test_the_others_must_connect_to_the_robots_address(role, endpoint):
    with pytest.raises(ValueError, match=rf"^endpoint: .*the {role} connects to the robot's address"):
        check_settings(settings(role, endpoint=endpoint))


def test_only_the_robot_needs_operator_names():
    check_settings(settings('operator', operator_names=()))


PORTS = st.one_of(st.integers(-5, 70_000).map(str), st.text(st.characters(categories=('Nd', 'No')), max_size=6))
ENDPOINTS = st.one_of(st.text(max_size=40), st.builds(
    '{}/{}:{}'.format, st.sampled_from(['tls', 'tcp', 'TLS', '']), st.text(max_size=12), PORTS))


@given(ENDPOINTS)
def test_any_endpoint_is_taken_or_refused_by_name(endpoint):
    try:
        check_settings(settings('robot', endpoint=endpoint))
    except ValueError as refusal:
        assert str(refusal).startswith('endpoint: ')
    else:
        host, _, port = endpoint[len('tls/'):].rpartition(':')
        assert endpoint.startswith('tls/') and host and 0 < int(port) < 65536 and port.isascii()


@given(st.text(max_size=20), st.sampled_from(['robot_name', 'operator_names', 'viewer_names']))
def test_any_name_is_taken_or_refused_naming_its_setting(name, setting):
    # no viewers beside the operator's name: an overlap is refused as viewer_names' whichever is tried
    changed = {'operator_names': ('operator',), 'viewer_names': (),
               setting: name if setting == 'robot_name' else (name,)}
    try:
        check_settings(settings('robot', **changed))
    except ValueError as refusal:
        assert str(refusal).startswith(f'{setting}: ')


# --- heartbeat_timeout -----------------------------------------------------------------------------

@pytest.mark.parametrize('period', [0.0, -0.05, math.nan, math.inf, -math.inf])
def test_a_heartbeat_period_that_is_no_positive_number_is_refused(period):
    with pytest.raises(ValueError, match='^heartbeat_period: .* is not a positive number of seconds'):
        heartbeat_timeout(period)


@given(st.floats(min_value=1e-6, max_value=1e6))
def test_the_heartbeat_timeout_is_one_and_a_half_periods(period):
    assert heartbeat_timeout(period) == 1.5 * period


# --- refuse_weakening on a lab's file ------------------------------------------------------------

# What a lab's file might set that the link's security rests on, each to a weaker value, with the
# words of its refusal.
WEAKENING = [
    ('transport/link/protocols', ['tcp', 'tls'], 'is ["tcp", "tls"], the link requires ["tls"]'),
    ('transport/link/tls/enable_mtls', False, 'is false, the link requires true'),
    ('transport/link/tls/verify_name_on_connect', False, 'is false, the link requires true'),
    ('transport/link/tls/root_ca_certificate', '/elsewhere/ca.crt', 'is set: the link sets it'),
    ('transport/link/tls/listen_private_key', '/elsewhere/k.key', 'is set: the link sets it'),
    ('transport/link/tls/listen_certificate', '/elsewhere/k.crt', 'is set: the link sets it'),
    ('transport/link/tls/connect_private_key', '/elsewhere/k.key', 'is set: the link sets it'),
    ('transport/link/tls/connect_certificate', '/elsewhere/k.crt', 'is set: the link sets it'),
    ('access_control/enabled', False, 'is false, the link requires true'),
    ('access_control/default_permission', 'allow', 'is "allow", the link requires "deny"'),
    ('access_control/rules', [{'id': 'all'}], 'is set: the link sets it'),
    ('access_control/subjects', [{'id': 'anyone'}], 'is set: the link sets it'),
    ('access_control/policies', [{'rules': ['all']}], 'is set: the link sets it'),
    ('listen/endpoints', ['tcp/0.0.0.0:7447'], 'is set: the link sets it'),
    ('listen/endpoints', {'peer': ['tls/0.0.0.0:7448']}, 'is set: the link sets it'),
    ('connect/endpoints', ['tcp/10.0.0.9:7447'], 'is set: the link sets it'),
    ('scouting/multicast/enabled', True, 'is true, the link requires false'),
    ('scouting/gossip/enabled', True, 'is true, the link requires false'),
]
REQUIRED = {
    'transport/link/protocols': ['tls'], 'transport/link/tls/enable_mtls': True,
    'transport/link/tls/verify_name_on_connect': True, 'access_control/enabled': True,
    'access_control/default_permission': 'deny', 'scouting/multicast/enabled': False,
    'scouting/gossip/enabled': False,
}


def nothing(path):
    return None


@pytest.mark.parametrize('path, value, words', WEAKENING)
def test_a_lab_file_that_weakens_the_link_is_refused_naming_the_key(path, value, words):
    with pytest.raises(ValueError) as refused:
        refuse_weakening({path: value}.get, nothing, 'lab.json5')
    message = str(refused.value)
    assert message.startswith(f'zenoh_config: {path} {words}') and message.endswith(' (lab.json5)'), message


def test_a_lab_file_of_what_the_link_leaves_open_passes():
    lab = {'transport/link/tx/batch_size': 8192, 'transport/link/rx/buffer_size': 1 << 20,
           'transport/link/tls/so_sndbuf': 1 << 20, 'qos/publication': [], 'id': 'aa'}
    read = []

    def reader(path):
        read.append(path)
        return lab.get(path)

    refuse_weakening(reader, nothing, 'lab.json5')
    assert not set(read) & set(lab)   # what it leaves open it never even reads


def test_the_link_s_own_values_and_zenoh_s_defaults_are_no_refusal():
    refuse_weakening(REQUIRED.get, nothing, 'lab.json5')
    # a key at Zenoh's own default is one the lab did not set (the link sets it over it anyway)
    defaults = {'access_control/enabled': False, 'scouting/multicast/enabled': True,
                'listen/endpoints': {'router': ['tcp/[::]:7447'], 'peer': ['tcp/[::]:0']}, 'connect/endpoints': []}
    refuse_weakening(defaults.get, defaults.get, 'lab.json5')


def test_the_first_weakening_key_is_the_one_named():
    lab = {'scouting/gossip/enabled': True, 'transport/link/protocols': ['tcp']}
    with pytest.raises(ValueError, match='^zenoh_config: transport/link/protocols '):
        refuse_weakening(lab.get, nothing, 'lab.json5')


# --- verify_session on the final configuration -----------------------------------------------------

def final(**changed):
    keys = {**REQUIRED, 'listen/endpoints': [ROBOT_ENDPOINT], 'connect/endpoints': []}
    return {**keys, **changed}.get


def test_a_tls_only_mutual_default_deny_configuration_is_verified():
    verify_session(final())
    verify_session(final(**{'listen/endpoints': None, 'connect/endpoints': [ROBOT_ENDPOINT, 'tls/10.0.0.3:1']}))


@pytest.mark.parametrize('path, value', [
    ('transport/link/protocols', ['tls', 'tcp']),
    ('transport/link/protocols', None),
    ('transport/link/tls/enable_mtls', False),
    ('transport/link/tls/enable_mtls', None),     # Zenoh's default: not mutual
    ('access_control/enabled', False),
    ('access_control/default_permission', 'allow'),
])
def test_a_final_configuration_that_is_not_secured_is_refused(path, value):
    with pytest.raises(ValueError, match=f'^{re.escape(path)}: {re.escape(json.dumps(value))}, expected '):
        verify_session(final(**{path: value}))


@pytest.mark.parametrize('side', ['listen', 'connect'])
def test_a_final_configuration_with_an_endpoint_not_over_tls_is_refused(side):
    with pytest.raises(ValueError, match="^endpoint: 'tcp/10.0.0.2:7447' is not a tls/ endpoint"):
        verify_session(final(**{f'{side}/endpoints': [ROBOT_ENDPOINT, 'tcp/10.0.0.2:7447']}))


# --- zenoh_config: what Zenoh is handed --------------------------------------------------------------

def read(config, path):
    return json.loads(config.get_json(path))


@pytest.mark.parametrize('role', ['robot', 'operator', 'viewer'])
def test_without_a_lab_file_zenoh_gets_every_key_the_link_sets(role):
    config = zenoh_config(settings(role))
    for path, value in session_settings(settings(role)).items():
        got = read(config, path)
        if isinstance(value, dict):   # Zenoh fills the keys left out with null
            got = {k: v for k, v in got.items() if v is not None}
            if path == 'access_control':
                got = {**got, 'rules': [{k: v for k, v in r.items() if v is not None} for r in got['rules']],
                       'subjects': [{k: v for k, v in s.items() if v is not None} for s in got['subjects']],
                       'policies': [{k: v for k, v in p.items() if v is not None} for p in got['policies']]}
        assert got == value, path


def lab_file(tmp_path, text):
    path = tmp_path / 'lab.json5'
    path.write_text(text)
    return str(path)


def test_a_lab_file_s_own_settings_are_kept(tmp_path):
    lab = lab_file(tmp_path, '{transport: {link: {tx: {batch_size: 8192}, rx: {buffer_size: 131072}}}, '
                             'queries_default_timeout: 2500}')
    config = zenoh_config(settings('robot'), lab)
    assert read(config, 'transport/link/tx/batch_size') == 8192
    assert read(config, 'transport/link/rx/buffer_size') == 131072
    assert read(config, 'queries_default_timeout') == 2500
    assert read(config, 'transport/link/tx/lease') == LEASE_MS   # the link's over the file's


def test_a_lab_file_at_zenoh_s_defaults_is_taken_and_secured(tmp_path):
    # enabled: false is Zenoh's default, so the file says nothing; the link turns access control on
    lab = lab_file(tmp_path, '{access_control: {enabled: false}, transport: {link: {tx: {lease: 10000}}}}')
    config = zenoh_config(settings('operator'), lab)
    assert read(config, 'access_control/enabled') is True
    assert read(config, 'access_control/default_permission') == 'deny'
    assert read(config, 'transport/link/tx/lease') == LEASE_MS


@pytest.mark.parametrize('text, key', [
    ('{transport: {link: {tls: {enable_mtls: false}}}}', 'transport/link/tls/enable_mtls'),
    ('{transport: {link: {protocols: ["tcp", "tls"]}}}', 'transport/link/protocols'),
    ('{access_control: {default_permission: "allow"}}', 'access_control/default_permission'),
    ('{scouting: {multicast: {enabled: true}}}', 'scouting/multicast/enabled'),
    ('{connect: {endpoints: ["tcp/10.0.0.9:7447"]}}', 'connect/endpoints'),
    ('{transport: {link: {tls: {root_ca_certificate: "/elsewhere/ca.crt"}}}}',
     'transport/link/tls/root_ca_certificate'),
])
def test_a_lab_file_that_weakens_the_link_is_refused(tmp_path, text, key):
    lab = lab_file(tmp_path, text)
    with pytest.raises(ValueError, match=f'^zenoh_config: {re.escape(key)} .*\\({re.escape(lab)}\\)$'):
        zenoh_config(settings('robot'), lab)


def test_a_lab_file_s_base64_tls_material_never_reaches_the_session(tmp_path):
    # Zenoh would take a base64 CA before the file the link names: the link sets TLS as one whole
    # section, so nothing of the file's TLS section is left
    lab = lab_file(tmp_path, '{transport: {link: {tls: {root_ca_certificate_base64: "QUJD", '
                             'connect_certificate_base64: "QUJD", connect_private_key_base64: "QUJD"}}}}')
    config = zenoh_config(settings('operator'), lab)
    for key in ('root_ca_certificate_base64', 'connect_certificate_base64', 'connect_private_key_base64'):
        assert read(config, f'transport/link/tls/{key}') is None, key
    assert read(config, 'transport/link/tls/root_ca_certificate') == '/tls/ca.crt'


@pytest.mark.parametrize('text', ['{transport: {link: ', '{no_such_key: 1}', '[1, 2]'])
def test_a_lab_file_zenoh_cannot_read_is_refused_naming_it(tmp_path, text):
    lab = lab_file(tmp_path, text)
    with pytest.raises(ValueError, match=f'^zenoh_config: {re.escape(lab)}: '):
        zenoh_config(settings('robot'), lab)


def test_a_missing_lab_file_is_refused_naming_it(tmp_path):
    missing = str(tmp_path / 'none.json5')
    with pytest.raises(ValueError, match=f'^zenoh_config: {re.escape(missing)}: '):
        zenoh_config(settings('robot'), missing)

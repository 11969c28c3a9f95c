"""The Zenoh session of each side, secured or refused (no rclpy).

Both sides are Zenoh peers with multicast and gossip scouting off: the robot
listens on its one ``tls/`` endpoint, the operator connects to it (retrying
in the background for as long as it runs, so either may start first or
restart). TLS 1.3 with mutual authentication is the only transport, and an
access control list, default deny, keyed on the peer certificate's common
name, allows each key of the allowlist (``catheter_link.contract``) one way:

- robot side: an operator name may publish the command keys and its own
  heartbeat, query the service keys, and subscribe to the state keys and the
  robot's heartbeat; a viewer name may only subscribe to the state keys and
  the robot's heartbeat.
- operator side: the robot's name may publish the state keys and its
  heartbeat, answer the service queries, and subscribe to the command keys
  and the operator's heartbeat.

A lab's own Zenoh file (``zenoh_config``: buffers, priorities, logging) is
read first, and refused if it sets anything the security rests on.
"""

import dataclasses
import json
import math

from catheter_link.contract import COMMAND_KEYS, SERVICE_KEYS, STATE_KEYS, heartbeat_key

ROLES = ('robot', 'operator', 'viewer')
# Zenoh's own lease: a transport that hears nothing for this long is closed and the
# operator's side reconnects. The link's heartbeat notices a loss long before.
LEASE_MS = 1000
KEEP_ALIVES_PER_LEASE = 4
RETRY_MS = (100, 1000)    # the operator's reconnection attempts: first and longest period

# What a lab's file may not set, with the value the link requires (None: the link sets it).
_GUARDED = {
    'transport/link/protocols': ['tls'],
    'transport/link/tls/enable_mtls': True,
    'transport/link/tls/verify_name_on_connect': True,
    'transport/link/tls/root_ca_certificate': None,
    'transport/link/tls/listen_private_key': None,
    'transport/link/tls/listen_certificate': None,
    'transport/link/tls/connect_private_key': None,
    'transport/link/tls/connect_certificate': None,
    'access_control/enabled': True,
    'access_control/default_permission': 'deny',
    'access_control/rules': None,
    'access_control/subjects': None,
    'access_control/policies': None,
    'listen/endpoints': None,
    'connect/endpoints': None,
    'scouting/multicast/enabled': False,
    'scouting/gossip/enabled': False,
}


@dataclasses.dataclass(frozen=True)
class LinkSettings:
    role: str                 # robot, operator or viewer
    endpoint: str             # tls/<address>:<port>: the robot listens there, the others connect
    tls_ca: str               # the site CA's certificate (PEM)
    tls_certificate: str      # this host's certificate, signed by the CA
    tls_key: str              # this host's key (0600)
    robot_name: str           # the common name of the robot's certificate
    operator_names: tuple     # common names that may steer (robot side)
    viewer_names: tuple = ()  # common names that may only watch (robot side)


def check_settings(settings):
    """The settings' own errors, as ValueError naming the setting (the files are checked apart)."""
    if settings.role not in ROLES:
        raise ValueError(f"role: {settings.role!r} is not one of {', '.join(ROLES)}")
    scheme, _, address = settings.endpoint.partition('/')
    if scheme != 'tls':
        raise ValueError(f"endpoint: {settings.endpoint!r} is not tls/<address>:<port>: the link runs over "
                         'TLS with mutual authentication only')
    host, _, port = address.rpartition(':')
    # ASCII digits only: str.isdigit() also takes '²' (which int() refuses) and '٣' (which Zenoh refuses)
    if not host or not (port.isascii() and port.isdigit()) or not 0 < int(port) < 65536:
        raise ValueError(f'endpoint: {settings.endpoint!r} is not tls/<address>:<port>')
    if settings.role != 'robot' and host.strip('[]') in ('0.0.0.0', '::'):
        raise ValueError(f'endpoint: {settings.endpoint!r}: the {settings.role} connects to the robot\'s address')
    for name in ('tls_ca', 'tls_certificate', 'tls_key'):
        if not getattr(settings, name):
            raise ValueError(f'{name}: not set: the link runs over TLS with mutual authentication only')
    named = [('robot_name', settings.robot_name)] + [('operator_names', n) for n in settings.operator_names] \
        + [('viewer_names', n) for n in settings.viewer_names]
    for setting, name in named:
        if not name or any(c in name for c in '*$#?'):
            raise ValueError(f'{setting}: {name!r} is not a certificate common name')
    if settings.role == 'robot' and not settings.operator_names:
        raise ValueError('operator_names: empty: no one could steer')
    both = set(settings.operator_names) & set(settings.viewer_names)
    if both:
        raise ValueError(f'viewer_names: {sorted(both)} also in operator_names')
    for name in ('operator_names', 'viewer_names'):
        if settings.robot_name in getattr(settings, name):
            raise ValueError(f'{name}: {settings.robot_name!r} is robot_name: the robot is no operator or viewer')


def _rule(rule_id, messages, flow, keys):
    return {'id': rule_id, 'messages': list(messages), 'flows': [flow], 'permission': 'allow',
            'key_exprs': list(keys)}


def access_control(settings):
    """The access control list of this side (default deny), keyed on certificate names."""
    commands, state, services = f'{COMMAND_KEYS}/**', f'{STATE_KEYS}/**', f'{SERVICE_KEYS}/**'
    robot_beat, operator_beat = heartbeat_key('robot'), heartbeat_key('operator')
    if settings.role == 'robot':
        rules = [
            # what an operator may send in: commands, its heartbeat, queries, subscriptions to the state
            _rule('operator-in', ['put'], 'ingress', [commands, operator_beat]),
            _rule('operator-queries', ['query'], 'ingress', [services]),
            _rule('watch-in', ['declare_subscriber'], 'ingress', [state, robot_beat]),
            # what goes out to an operator: the state, the replies, where commands and queries go
            _rule('watch-out', ['put'], 'egress', [state, robot_beat]),
            _rule('operator-replies', ['reply'], 'egress', [services]),
            _rule('operator-routes', ['declare_subscriber'], 'egress', [commands, operator_beat]),
            _rule('operator-services', ['declare_queryable'], 'egress', [services]),
        ]
        steer = ['operator-in', 'operator-queries', 'watch-in', 'watch-out', 'operator-replies',
                 'operator-routes', 'operator-services']
        subjects = [{'id': 'operators', 'cert_common_names': list(settings.operator_names)}]
        policies = [{'rules': steer, 'subjects': ['operators']}]
        if settings.viewer_names:
            subjects.append({'id': 'viewers', 'cert_common_names': list(settings.viewer_names)})
            policies.append({'rules': ['watch-in', 'watch-out'], 'subjects': ['viewers']})
    else:
        rules = [
            _rule('robot-in', ['put'], 'ingress', [state, robot_beat]),
            _rule('robot-replies', ['reply'], 'ingress', [services]),
            _rule('robot-routes', ['declare_subscriber'], 'ingress', [commands, operator_beat]),
            _rule('robot-services', ['declare_queryable'], 'ingress', [services]),
            _rule('to-robot', ['put'], 'egress', [commands, operator_beat]),
            _rule('queries', ['query'], 'egress', [services]),
            _rule('watch', ['declare_subscriber'], 'egress', [state, robot_beat]),
        ]
        if settings.role == 'viewer':   # watches only: nothing of its own goes to the robot
            rules = [r for r in rules if r['id'] in ('robot-in', 'watch')]
        subjects = [{'id': 'robot', 'cert_common_names': [settings.robot_name]}]
        policies = [{'rules': [r['id'] for r in rules], 'subjects': ['robot']}]
    for subject in subjects:
        subject['link_protocols'] = ['tls']
    return {'enabled': True, 'default_permission': 'deny', 'rules': rules, 'subjects': subjects,
            'policies': policies}


def session_settings(settings):
    """Every key the link sets in the Zenoh configuration: path -> value."""
    robot = settings.role == 'robot'
    tls = {'root_ca_certificate': settings.tls_ca, 'enable_mtls': True, 'verify_name_on_connect': True,
           'close_link_on_expiration': True}
    side = 'listen' if robot else 'connect'
    tls[f'{side}_private_key'] = settings.tls_key
    tls[f'{side}_certificate'] = settings.tls_certificate
    return {
        'mode': 'peer',
        'scouting/multicast/enabled': False,
        'scouting/gossip/enabled': False,
        'listen/endpoints': [settings.endpoint] if robot else [],
        'connect/endpoints': [] if robot else [settings.endpoint],
        # the operator keeps trying: open() returns at once, the link comes when the robot answers
        'connect/timeout_ms': -1,
        'connect/exit_on_failure': False,
        'connect/retry': {'period_init_ms': RETRY_MS[0], 'period_max_ms': RETRY_MS[1],
                          'period_increase_factor': 2},
        'transport/link/protocols': ['tls'],
        'transport/link/tls': tls,
        'transport/link/tx/lease': LEASE_MS,
        'transport/link/tx/keep_alive': KEEP_ALIVES_PER_LEASE,
        'access_control': access_control(settings),
    }


def refuse_weakening(read, default, source):
    """Raise ValueError naming the first key of a lab's file that the security rests on.

    ``read(path)`` returns the file's value at ``path``, ``default(path)`` Zenoh's own default
    there: a key left at the default is one the lab did not set."""
    for path, required in _GUARDED.items():
        value = read(path)
        if value is None or value == required or value == default(path):
            continue
        what = (f'is {json.dumps(value)}, the link requires {json.dumps(required)}' if required is not None
                else 'is set: the link sets it from its own parameters')
        raise ValueError(f'zenoh_config: {path} {what} ({source})')


def verify_session(read):
    """Raise ValueError unless the final configuration is TLS-only, mutual, and default deny."""
    required = {'transport/link/protocols': ['tls'], 'transport/link/tls/enable_mtls': True,
                'access_control/enabled': True, 'access_control/default_permission': 'deny'}
    for path, value in required.items():
        if read(path) != value:
            raise ValueError(f'{path}: {json.dumps(read(path))}, expected {json.dumps(value)}')
    for side in ('listen', 'connect'):
        for endpoint in read(f'{side}/endpoints') or []:
            if not str(endpoint).startswith('tls/'):
                raise ValueError(f'endpoint: {endpoint!r} is not a tls/ endpoint')


def heartbeat_timeout(period):
    """How long without a heartbeat means lost: 1.5 periods, checked every half period, so a
    loss is seen within two periods of the last heartbeat (and of the loss)."""
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f'heartbeat_period: {period!r} is not a positive number of seconds')
    return 1.5 * period


def zenoh_config(settings, lab_file=''):
    """The Zenoh configuration of this side: a lab's file, refused if it weakens the link, with
    every key of ``session_settings`` set over it, verified once more as a whole."""
    import zenoh   # here, so that the rules above read and test without a Zenoh session

    def reader(config):
        return lambda path: json.loads(config.get_json(path))

    if lab_file:
        try:
            config = zenoh.Config.from_file(lab_file)
        except zenoh.ZError as exc:
            raise ValueError(f'zenoh_config: {lab_file}: {exc}') from None
        refuse_weakening(reader(config), reader(zenoh.Config()), lab_file)
    else:
        config = zenoh.Config()
    for path, value in session_settings(settings).items():
        config.insert_json5(path, json.dumps(value))
    verify_session(reader(config))
    return config

"""make_certs' certificates as Zenoh's TLS (rustls) takes them: mutual TLS on the loopback, in process."""

import json

import pytest
import zenoh

from catheter_link.certs import make_site

# bounded: a loopback connection opens in milliseconds; a refused one is retried until this (ms)
CONNECT_TIMEOUT_MS = 3000
QUERY_TIMEOUT = 5.0


@pytest.fixture(scope='module')
def site(tmp_path_factory):
    hosts = {'robot': ['127.0.0.1', 'robot.lan'], 'operator': ['10.0.0.1'], 'viewer': []}
    return make_site(tmp_path_factory.mktemp('site'), hosts)


def config(files, listen=(), connect=()):
    """A peer with TLS on both sides, as the link configures one (no multicast scouting)."""
    settings = zenoh.Config()
    settings.insert_json5('mode', '"peer"')
    settings.insert_json5('scouting/multicast/enabled', 'false')
    settings.insert_json5('adminspace/enabled', 'true')  # to read the port the listener got
    settings.insert_json5('listen/endpoints', json.dumps(list(listen)))
    settings.insert_json5('connect/endpoints', json.dumps(list(connect)))
    settings.insert_json5('connect/exit_on_failure', 'true')
    settings.insert_json5('connect/timeout_ms', str(CONNECT_TIMEOUT_MS))
    settings.insert_json5('transport/link/tls', json.dumps({
        'root_ca_certificate': str(files.ca),
        'listen_private_key': str(files.key), 'listen_certificate': str(files.certificate),
        'connect_private_key': str(files.key), 'connect_certificate': str(files.certificate),
        'enable_mtls': True, 'verify_name_on_connect': True}))
    return settings


@pytest.fixture
def robot(site):
    session = zenoh.open(config(site.hosts['robot'], listen=['tls/127.0.0.1:0']))
    yield session
    session.close()


def locator(session):
    replies = session.get(f'@/{session.zid()}/peer', timeout=QUERY_TIMEOUT)
    return [json.loads(bytes(r.ok.payload.to_bytes()))['locators'][0] for r in replies if r.ok][0]


@pytest.mark.parametrize('client', ['operator', 'viewer'])
def test_a_host_of_the_site_connects(site, robot, client):
    session = zenoh.open(config(site.hosts[client], connect=[locator(robot)]))
    try:
        assert robot.zid() in session.info.peers_zid()
    finally:
        session.close()


@pytest.mark.slow
def test_a_host_of_another_ca_is_refused(site, robot, tmp_path):
    stranger = make_site(tmp_path, {'operator': ['10.0.0.1']}).hosts['operator']
    # it trusts the robot's CA, but the robot does not trust its certificate
    trusting = type(stranger)(key=stranger.key, certificate=stranger.certificate, ca=site.hosts['robot'].ca,
                              request=stranger.request)
    with pytest.raises(zenoh.ZError, match='Unable to connect'):
        zenoh.open(config(trusting, connect=[locator(robot)]))


@pytest.mark.slow
def test_a_server_whose_certificate_lacks_the_address_is_refused(site):
    # the operator's certificate names 10.0.0.1 only: listening on 127.0.0.1 it is not who the robot dials
    operator = zenoh.open(config(site.hosts['operator'], listen=['tls/127.0.0.1:0']))
    try:
        with pytest.raises(zenoh.ZError, match='Unable to connect'):
            zenoh.open(config(site.hosts['robot'], connect=[locator(operator)]))
    finally:
        operator.close()

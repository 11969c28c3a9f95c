"""catheter_common.tls: every refusal of bad TLS material names its setting, and the contexts' handshake."""

import datetime
import os
import socket
import ssl
import threading

import pytest
from cryptography.hazmat.primitives.asymmetric import ec

from catheter_common import tls
from catheter_common.tls import (TlsMaterialError, check_tls_files, client_ssl_context, peer_common_name,
                                 server_ssl_context)
from catheter_link.certs import TRIAL_CA_NAME, make_ca, make_request, make_site, sign_request

NAMES = {'ca': 'tls_ca', 'certificate': 'tls_certificate', 'key': 'tls_key'}
HOSTS = {'robot': ['127.0.0.1', 'robot.lan'], 'operator': ['10.0.0.1'], 'viewer': []}
UTC = datetime.timezone.utc
# bounded: a handshake on the loopback takes milliseconds
SOCKET_TIMEOUT = 10.0


@pytest.fixture(scope='module')
def site(tmp_path_factory):
    return make_site(tmp_path_factory.mktemp('site'), HOSTS)


def check(files, **replaced):
    arguments = {'ca': files.ca, 'certificate': files.certificate, 'key': files.key, **replaced}
    return check_tls_files(arguments['ca'], arguments['certificate'], arguments['key'], NAMES)


def test_good_material_gives_the_identity(site):
    identity = check(site.hosts['robot'])
    assert identity.common_name == 'robot'
    assert identity.dns_names == ('robot.lan',)
    assert [str(a) for a in identity.ip_addresses] == ['127.0.0.1']
    assert identity.san_names == ('robot.lan', '127.0.0.1')
    left = identity.not_after - datetime.datetime.now(UTC)
    assert datetime.timedelta(days=89) < left <= datetime.timedelta(days=90)
    assert check(site.hosts['viewer']).san_names == ()


@pytest.mark.parametrize('role', ['ca', 'certificate', 'key'])
def test_a_missing_file_names_its_setting(site, tmp_path, role):
    missing = tmp_path / 'nothing.pem'
    with pytest.raises(TlsMaterialError, match=rf"^{NAMES[role]} '{missing}': no such file"):
        check(site.hosts['robot'], **{role: missing})


@pytest.mark.parametrize('role', ['ca', 'certificate', 'key'])
def test_an_unset_file_names_its_setting(site, role):
    with pytest.raises(TlsMaterialError, match=rf'^{NAMES[role]}: not set'):
        check(site.hosts['robot'], **{role: ''})


def test_an_unreadable_file_names_its_setting(site, monkeypatch):
    # what a file of another user gives (root reads every file, so the refusal is made by hand)
    def refuse(path, *args, **kwargs):
        raise PermissionError(13, 'Permission denied', str(path))

    monkeypatch.setattr(tls, 'open', refuse, raising=False)
    with pytest.raises(TlsMaterialError, match=r"^tls_ca '.*': cannot be read \(Permission denied\)"):
        check(site.hosts['robot'])


def test_a_file_that_is_no_pem_names_its_setting(site, tmp_path):
    garbage = tmp_path / 'garbage.pem'
    garbage.write_text('not PEM\n')
    garbage.chmod(0o600)
    with pytest.raises(TlsMaterialError, match=r"^tls_ca '.*': no PEM certificate"):
        check(site.hosts['robot'], ca=garbage)
    with pytest.raises(TlsMaterialError, match=r"^tls_key '.*': no PEM private key"):
        check(site.hosts['robot'], key=garbage)


@pytest.mark.parametrize('mode', [0o644, 0o640, 0o604, 0o620, 0o602])
def test_a_key_others_may_read_or_write_is_refused_like_ssh_does(site, tmp_path, mode):
    key = tmp_path / 'robot.key'
    key.write_bytes(site.hosts['robot'].key.read_bytes())
    key.chmod(mode)
    with pytest.raises(TlsMaterialError, match=rf"^tls_key '{key}': group or others may read or write it "
                                               rf'\(mode {mode:04o}\): chmod 600 {key}$'):
        check(site.hosts['robot'], key=key)
    key.chmod(0o600)
    assert check(site.hosts['robot'], key=key).common_name == 'robot'


def test_an_expired_certificate_is_refused_with_its_dates(tmp_path):
    long_ago = datetime.datetime(2020, 3, 1, 12, 0, tzinfo=UTC)
    old = make_site(tmp_path, {'robot': ['127.0.0.1']}, days=30, now=long_ago)
    with pytest.raises(TlsMaterialError, match=r"^tls_certificate '.*': expired \(valid from 2020-03-01 11:55 "
                                               r'to 2020-03-31 11:55 UTC, now'):
        check_tls_files(tmp_path / 'robot' / 'ca.crt', old.hosts['robot'].certificate, old.hosts['robot'].key,
                        NAMES, now=datetime.datetime(2020, 6, 1, tzinfo=UTC))
    ok = check_tls_files(old.ca_certificate, old.hosts['robot'].certificate, old.hosts['robot'].key, NAMES,
                         now=long_ago + datetime.timedelta(days=1))
    assert ok.not_after == datetime.datetime(2020, 3, 31, 11, 55, tzinfo=UTC)


def test_a_certificate_not_yet_valid_is_refused_with_its_dates(tmp_path):
    now = datetime.datetime.now(UTC)
    make_ca(tmp_path / 'ca', 'site CA', now=now - datetime.timedelta(days=1))
    key, request = make_request(tmp_path, 'robot', ['127.0.0.1'])
    # signed on an offline machine whose clock is two days ahead
    sign_request(tmp_path / 'ca', request, tmp_path / 'robot.crt', now=now + datetime.timedelta(days=2))
    with pytest.raises(TlsMaterialError, match=r"^tls_certificate '.*': not yet valid \(valid from "
                                               r'\d{4}-\d\d-\d\d \d\d:\d\d to .* UTC, now .*is this clock right'):
        check_tls_files(tmp_path / 'ca' / 'ca.crt', tmp_path / 'robot.crt', key, NAMES)


def test_a_directory_for_a_file_names_its_setting(site, tmp_path):
    with pytest.raises(TlsMaterialError, match=rf"^tls_certificate '{tmp_path}': a directory"):
        check(site.hosts['robot'], certificate=tmp_path)


def test_an_expired_ca_is_refused(tmp_path):
    start = datetime.datetime(2020, 1, 1, tzinfo=UTC)
    make_ca(tmp_path / 'ca', 'old CA', days=2, now=start)
    _, request = make_request(tmp_path / 'robot', 'robot', ['127.0.0.1'])
    sign_request(tmp_path / 'ca', request, tmp_path / 'robot' / 'robot.crt', days=1, now=start)
    with pytest.raises(TlsMaterialError, match=r"^tls_ca '.*': expired"):
        check_tls_files(tmp_path / 'ca' / 'ca.crt', tmp_path / 'robot' / 'robot.crt',
                        tmp_path / 'robot' / 'robot.key', NAMES, now=start + datetime.timedelta(days=3))


def test_a_certificate_of_another_ca_is_refused(site, tmp_path):
    other = make_site(tmp_path, {'robot': ['127.0.0.1']})
    with pytest.raises(TlsMaterialError, match=r"^tls_certificate '.*': not signed by the CA of tls_ca"):
        check(site.hosts['robot'], certificate=other.hosts['robot'].certificate,
              key=other.hosts['robot'].key)


def test_a_forged_certificate_with_the_cas_name_is_refused(site, tmp_path):
    # another CA under the very same name: only the signature tells them apart
    make_ca(tmp_path / 'ca', TRIAL_CA_NAME)
    _, request = make_request(tmp_path, 'robot', ['127.0.0.1'])
    sign_request(tmp_path / 'ca', request, tmp_path / 'robot.crt')
    with pytest.raises(TlsMaterialError, match=r"^tls_certificate '.*': not signed by the CA"):
        check(site.hosts['robot'], certificate=tmp_path / 'robot.crt', key=tmp_path / 'robot.key')


def test_the_key_of_another_certificate_is_refused(site):
    with pytest.raises(TlsMaterialError, match=r"^tls_key '.*': not the key of tls_certificate .*'robot'"):
        check(site.hosts['robot'], key=site.hosts['operator'].key)


def test_a_ca_file_that_holds_no_ca_is_refused(site):
    with pytest.raises(TlsMaterialError, match=r"^tls_ca '.*': CN=operator.* is not a CA"):
        check(site.hosts['robot'], ca=site.hosts['operator'].certificate)


def test_the_cas_own_certificate_as_a_hosts_is_refused(site):
    with pytest.raises(TlsMaterialError, match=r"^tls_certificate '.*': a CA's certificate \(CN=.*\), not a host's"):
        check(site.hosts['robot'], certificate=site.ca_certificate, key=site.ca_key)


def test_an_encrypted_key_is_refused(site, tmp_path):
    from cryptography.hazmat.primitives import serialization
    key = ec.generate_private_key(ec.SECP256R1())
    encrypted = tmp_path / 'encrypted.key'
    descriptor = os.open(encrypted, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(descriptor, 'wb') as stream:
        stream.write(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                       serialization.BestAvailableEncryption(b'secret')))
    with pytest.raises(TlsMaterialError, match=r"^tls_key '.*': encrypted"):
        check(site.hosts['robot'], key=encrypted)


def test_the_error_carries_the_setting_apart(site):
    with pytest.raises(TlsMaterialError) as refused:
        check(site.hosts['robot'], key=site.hosts['operator'].key)
    assert refused.value.setting == 'tls_key'
    assert refused.value.detail.startswith(f" '{site.hosts['operator'].key}': not the key")
    assert str(refused.value) == refused.value.setting + refused.value.detail


def test_the_errors_are_value_errors_and_names_default_to_the_roles(site, tmp_path):
    with pytest.raises(ValueError, match=r"^key '.*': no such file"):
        check_tls_files(site.ca_certificate, site.hosts['robot'].certificate, tmp_path / 'none')
    with pytest.raises(ValueError, match=r"^names: no setting name for \['key'\]"):
        check_tls_files(site.ca_certificate, site.hosts['robot'].certificate, site.hosts['robot'].key,
                        {'ca': 'a', 'certificate': 'b'})


# -- the contexts: a mutually authenticated handshake on the loopback ----------------------------------


def serve_once(context, outcome):
    """A listening socket on 127.0.0.1 whose thread accepts one connection with ``context``."""
    listener = socket.create_server(('127.0.0.1', 0))
    listener.settimeout(SOCKET_TIMEOUT)

    def accept():
        try:
            connection, _ = listener.accept()
            connection.settimeout(SOCKET_TIMEOUT)
            with context.wrap_socket(connection, server_side=True) as tls:
                outcome['client'] = peer_common_name(tls)
                outcome['version'] = tls.version()
                tls.sendall(b'ok')
        except (ssl.SSLError, OSError) as exc:
            outcome['error'] = exc
        finally:
            listener.close()

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    return listener.getsockname()[1], thread


def connect(context, port, server_hostname):
    with socket.create_connection(('127.0.0.1', port), timeout=SOCKET_TIMEOUT) as raw:
        with context.wrap_socket(raw, server_hostname=server_hostname) as tls:
            return peer_common_name(tls), tls.recv(2)


def test_mutual_tls_handshake_on_the_loopback(site):
    robot, operator = site.hosts['robot'], site.hosts['operator']
    outcome = {}
    port, thread = serve_once(server_ssl_context(robot.ca, robot.certificate, robot.key, True, NAMES), outcome)
    server_name, data = connect(client_ssl_context(operator.ca, operator.certificate, operator.key, NAMES),
                                port, '127.0.0.1')
    thread.join(SOCKET_TIMEOUT)
    assert not thread.is_alive()
    assert 'error' not in outcome, outcome
    assert (server_name, data) == ('robot', b'ok')
    assert outcome['client'] == 'operator'
    assert outcome['version'] == 'TLSv1.3'


def test_a_client_without_a_certificate_is_refused(site):
    robot, viewer = site.hosts['robot'], site.hosts['viewer']
    outcome = {}
    port, thread = serve_once(server_ssl_context(robot.ca, robot.certificate, robot.key, True, NAMES), outcome)
    # TLS 1.3: the client finishes its side before the server's refusal arrives, which its first read sees
    with pytest.raises((ssl.SSLError, ConnectionError)):
        connect(client_ssl_context(viewer.ca, names=NAMES), port, 'robot.lan')
    thread.join(SOCKET_TIMEOUT)
    assert not thread.is_alive()
    assert isinstance(outcome.get('error'), ssl.SSLError), outcome
    assert 'certificate' in str(outcome['error']).lower()


def test_a_server_name_not_in_the_certificate_is_refused(site):
    robot, operator = site.hosts['robot'], site.hosts['operator']
    outcome = {}
    port, thread = serve_once(server_ssl_context(robot.ca, robot.certificate, robot.key, True, NAMES), outcome)
    with pytest.raises(ssl.SSLCertVerificationError, match='match'):
        connect(client_ssl_context(operator.ca, operator.certificate, operator.key, NAMES), port, 'other.lan')
    thread.join(SOCKET_TIMEOUT)
    assert not thread.is_alive()


def test_a_server_of_another_ca_is_refused(site, tmp_path):
    other = make_site(tmp_path, {'robot': ['127.0.0.1']}).hosts['robot']
    operator = site.hosts['operator']
    outcome = {}
    port, thread = serve_once(server_ssl_context(other.ca, other.certificate, other.key, True, NAMES), outcome)
    with pytest.raises(ssl.SSLCertVerificationError):
        connect(client_ssl_context(operator.ca, operator.certificate, operator.key, NAMES), port, '127.0.0.1')
    thread.join(SOCKET_TIMEOUT)
    assert not thread.is_alive()


def test_the_contexts_are_tls_1_3_only_and_check_the_files_first(site, tmp_path):
    robot = site.hosts['robot']
    server = server_ssl_context(robot.ca, robot.certificate, robot.key, False, NAMES)
    assert server.minimum_version == ssl.TLSVersion.TLSv1_3 and server.verify_mode == ssl.CERT_NONE
    client = client_ssl_context(robot.ca, names=NAMES)
    assert client.minimum_version == ssl.TLSVersion.TLSv1_3
    assert client.check_hostname and client.verify_mode == ssl.CERT_REQUIRED
    with pytest.raises(TlsMaterialError, match='^tls_key: not set'):
        client_ssl_context(robot.ca, robot.certificate, None, NAMES)
    with pytest.raises(TlsMaterialError, match="^tls_key '.*': not the key"):
        server_ssl_context(robot.ca, robot.certificate, site.hosts['operator'].key, True, NAMES)


def test_the_tls_module_imports_no_rclpy():
    import ast
    import catheter_common.tls
    import catheter_link.certs
    for module in (catheter_common.tls, catheter_link.certs):
        tree = ast.parse(open(module.__file__).read())
        imported = {alias.name.split('.')[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                    for alias in node.names}
        imported |= {node.module.split('.')[0] for node in ast.walk(tree)
                     if isinstance(node, ast.ImportFrom) and node.module}
        assert 'rclpy' not in imported, module.__name__

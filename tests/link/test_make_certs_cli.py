"""make_certs end to end, as a lab runs it: each subcommand in its own process, and openssl's verdict."""

import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID

pytestmark = pytest.mark.processes

MAKE_CERTS = Path(sys.executable).parent / 'make_certs'
# bounded: each command makes a key or two
COMMAND_TIMEOUT = 60


def make_certs(*arguments):
    return subprocess.run([str(MAKE_CERTS), *map(str, arguments)], capture_output=True, text=True,
                          timeout=COMMAND_TIMEOUT)


def openssl_verify(ca, certificate):
    openssl = shutil.which('openssl')
    if openssl is None:
        pytest.skip('openssl is not installed: the chain is not checked by a second implementation')
    return subprocess.run([openssl, 'verify', '-CAfile', str(ca), str(certificate)], capture_output=True,
                          text=True, timeout=COMMAND_TIMEOUT)


def test_the_procedure_step_by_step(tmp_path):
    offline, robot_host = tmp_path / 'offline', tmp_path / 'robot-host'
    made = make_certs('ca', '--dir', offline, '--name', 'Vascular lab site CA')
    assert made.returncode == 0, made.stderr
    assert 'keep it on this offline machine' in made.stdout
    requested = make_certs('request', '--dir', robot_host, '--name', 'robot', '--san', '10.0.0.2', 'robot.lan')
    assert requested.returncode == 0, requested.stderr
    signed = make_certs('sign', '--ca', offline, '--csr', robot_host / 'robot.csr', '--out', offline / 'robot.crt',
                        '--role', 'robot')
    assert signed.returncode == 0, signed.stderr
    assert 'CN:         robot' in signed.stdout and 'SANs:       robot.lan, 10.0.0.2' in signed.stdout
    assert 'days left:  90.0' in signed.stdout
    for path in (offline / 'ca.key', offline / 'ca.crt', robot_host / 'robot.key', robot_host / 'robot.csr',
                 offline / 'robot.crt'):
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    certificate = x509.load_pem_x509_certificate((offline / 'robot.crt').read_bytes())
    assert list(certificate.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value) == [
        ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
    shown = make_certs('show', offline / 'robot.crt')
    assert shown.returncode == 0, shown.stderr
    assert 'issuer:     CN=Vascular lab site CA' in shown.stdout and 'days left:  90.0' in shown.stdout
    verified = openssl_verify(offline / 'ca.crt', offline / 'robot.crt')
    assert verified.returncode == 0, verified.stdout + verified.stderr
    assert verified.stdout.strip().endswith(': OK')


def test_a_site_in_one_go(tmp_path):
    made = make_certs('site', tmp_path, '--hosts', 'robot=10.0.0.2', 'operator=10.0.0.1', 'viewer')
    assert made.returncode == 0, made.stderr
    assert 'a real site keeps the CA on an offline machine' in made.stdout
    for name in ('robot', 'operator', 'viewer'):
        for suffix in ('.key', '.crt', '.csr'):
            assert stat.S_IMODE((tmp_path / name / f'{name}{suffix}').stat().st_mode) == 0o600
        verified = openssl_verify(tmp_path / 'ca' / 'ca.crt', tmp_path / name / f'{name}.crt')
        assert verified.returncode == 0, verified.stdout + verified.stderr
    # purpose-wise too: each host is a TLS server and a client of the link
    for purpose in ('sslserver', 'sslclient'):
        openssl = shutil.which('openssl')
        checked = subprocess.run([openssl, 'verify', '-purpose', purpose, '-CAfile', str(tmp_path / 'ca' / 'ca.crt'),
                                  str(tmp_path / 'robot' / 'robot.crt')], capture_output=True, text=True,
                                 timeout=COMMAND_TIMEOUT)
        assert checked.returncode == 0, checked.stdout + checked.stderr


def test_openssl_refuses_a_certificate_of_another_ca(tmp_path):
    assert make_certs('site', tmp_path / 'one', '--hosts', 'robot=10.0.0.2').returncode == 0
    assert make_certs('site', tmp_path / 'two', '--hosts', 'robot=10.0.0.2').returncode == 0
    verified = openssl_verify(tmp_path / 'one' / 'ca' / 'ca.crt', tmp_path / 'two' / 'robot' / 'robot.crt')
    assert verified.returncode != 0


def test_a_public_san_exits_2_naming_it(tmp_path):
    refused = make_certs('request', '--dir', tmp_path, '--name', 'robot', '--san', '10.0.0.2', 'robot.example.com')
    assert refused.returncode == 2
    assert refused.stderr.startswith("make_certs request: error: --san 'robot.example.com': a public CA could "
                                     'sign this name')
    assert list(tmp_path.iterdir()) == []
    refused = make_certs('site', tmp_path, '--hosts', 'robot=8.8.8.8')
    assert refused.returncode == 2 and "--san '8.8.8.8': a public address" in refused.stderr


def test_overwriting_exits_2_and_keeps_the_file(tmp_path):
    assert make_certs('ca', '--dir', tmp_path, '--name', 'site CA').returncode == 0
    key = (tmp_path / 'ca.key').read_bytes()
    again = make_certs('ca', '--dir', tmp_path, '--name', 'site CA')
    assert again.returncode == 2
    assert 'ca.key exists already; refusing to overwrite' in again.stderr
    assert (tmp_path / 'ca.key').read_bytes() == key


def test_bad_arguments_exit_2_naming_them(tmp_path):
    assert make_certs('ca', '--dir', tmp_path / 'ca', '--name', 'site CA').returncode == 0
    assert make_certs('request', '--dir', tmp_path, '--name', 'robot', '--san', '10.0.0.2').returncode == 0
    too_long = make_certs('sign', '--ca', tmp_path / 'ca', '--csr', tmp_path / 'robot.csr', '--out',
                          tmp_path / 'robot.crt', '--days', '398')
    assert too_long.returncode == 2 and '--days 398: expected a whole number of days from 1 to 397' in too_long.stderr
    bad_role = make_certs('sign', '--ca', tmp_path / 'ca', '--csr', tmp_path / 'robot.csr', '--out',
                          tmp_path / 'robot.crt', '--role', 'admin')
    assert bad_role.returncode == 2 and '--role' in bad_role.stderr  # argparse's choices
    no_ca = make_certs('sign', '--ca', tmp_path, '--csr', tmp_path / 'robot.csr', '--out', tmp_path / 'robot.crt')
    assert no_ca.returncode == 2 and f"--ca '{tmp_path}': no ca.key in it" in no_ca.stderr
    missing = make_certs('show', tmp_path / 'none.crt')
    assert missing.returncode == 2 and 'none.crt' in missing.stderr
    assert not (tmp_path / 'robot.crt').exists()


def test_a_passphrase_file_encrypts_the_ca_key(tmp_path):
    passphrase = tmp_path / 'passphrase'
    passphrase.write_text('correct horse battery staple\n')
    made = make_certs('ca', '--dir', tmp_path / 'ca', '--name', 'site CA', '--passphrase-file', passphrase)
    assert made.returncode == 0, made.stderr
    assert 'ENCRYPTED PRIVATE KEY' in (tmp_path / 'ca' / 'ca.key').read_text()
    assert make_certs('request', '--dir', tmp_path, '--name', 'robot', '--san', '127.0.0.1').returncode == 0
    arguments = ('sign', '--ca', tmp_path / 'ca', '--csr', tmp_path / 'robot.csr', '--out', tmp_path / 'robot.crt')
    without = make_certs(*arguments)
    assert without.returncode == 2 and 'give --passphrase-file' in without.stderr
    signed = make_certs(*arguments, '--passphrase-file', passphrase)
    assert signed.returncode == 0, signed.stderr

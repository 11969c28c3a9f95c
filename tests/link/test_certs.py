"""catheter_link.certs: what the certificates carry, read back with cryptography, and what the tool refuses."""

import datetime
import stat

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from catheter_link.certs import (CA_DAYS, HOST_DAYS, MAX_HOST_DAYS, check_private_san, describe, make_ca,
                                 make_request, make_site, parse_hosts, sign_request)

UTC = datetime.timezone.utc
NOW = datetime.datetime(2027, 1, 4, 9, 30, tzinfo=UTC)
HOSTS = {'robot': ['10.0.0.2', 'robot.lan', '127.0.0.1'], 'operator': '10.0.0.1', 'viewer': []}


@pytest.fixture(scope='module')
def site(tmp_path_factory):
    return make_site(tmp_path_factory.mktemp('site'), HOSTS, now=NOW)


def certificate(path):
    return x509.load_pem_x509_certificate(path.read_bytes())


def extension(cert, kind):
    return cert.extensions.get_extension_for_class(kind)


def test_every_file_is_0600(site):
    paths = [site.ca_key, site.ca_certificate]
    for files in site.hosts.values():
        paths += [files.key, files.certificate, files.ca, files.request]
    for path in paths:
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path


def test_the_ca(site):
    ca = certificate(site.ca_certificate)
    assert ca.issuer == ca.subject
    constraints = extension(ca, x509.BasicConstraints)
    assert constraints.critical and constraints.value.ca and constraints.value.path_length == 0
    usage = extension(ca, x509.KeyUsage).value
    assert usage.key_cert_sign and usage.crl_sign and not usage.digital_signature
    assert ca.not_valid_after_utc - ca.not_valid_before_utc == datetime.timedelta(days=CA_DAYS)
    assert ca.not_valid_before_utc <= NOW
    ca.verify_directly_issued_by(ca)
    assert isinstance(ca.public_key(), ec.EllipticCurvePublicKey) and ca.public_key().curve.name == 'secp256r1'


def test_the_keys_are_unencrypted_pkcs8_p256(site):
    for path in [site.ca_key] + [files.key for files in site.hosts.values()]:
        text = path.read_text()
        assert text.startswith('-----BEGIN PRIVATE KEY-----'), path  # PKCS#8, not SEC1's EC PRIVATE KEY
        key = serialization.load_pem_private_key(text.encode(), password=None)
        assert key.curve.name == 'secp256r1'


def test_a_host_certificate(site):
    ca = certificate(site.ca_certificate)
    robot = certificate(site.hosts['robot'].certificate)
    robot.verify_directly_issued_by(ca)
    assert robot.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == 'robot'
    assert robot.subject.get_attributes_for_oid(NameOID.ORGANIZATIONAL_UNIT_NAME)[0].value == 'robot'
    assert robot.not_valid_after_utc - robot.not_valid_before_utc == datetime.timedelta(days=HOST_DAYS)
    assert robot.not_valid_before_utc <= NOW < robot.not_valid_before_utc + datetime.timedelta(minutes=10)
    usages = extension(robot, x509.ExtendedKeyUsage).value
    assert list(usages) == [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
    usage = extension(robot, x509.KeyUsage)
    assert usage.critical and usage.value.digital_signature and not usage.value.key_cert_sign
    constraints = extension(robot, x509.BasicConstraints)
    assert constraints.critical and not constraints.value.ca
    alternatives = extension(robot, x509.SubjectAlternativeName).value
    assert alternatives.get_values_for_type(x509.DNSName) == ['robot.lan']
    assert [str(a) for a in alternatives.get_values_for_type(x509.IPAddress)] == ['10.0.0.2', '127.0.0.1']
    key = serialization.load_pem_private_key(site.hosts['robot'].key.read_bytes(), password=None)
    assert key.public_key() == robot.public_key()


def test_a_host_without_sans_is_a_client_only(site):
    viewer = certificate(site.hosts['viewer'].certificate)
    with pytest.raises(x509.ExtensionNotFound):
        extension(viewer, x509.SubjectAlternativeName)
    assert any('none (it can be a client only)' in line for line in describe(viewer, now=NOW))


def test_each_host_gets_the_sites_ca_certificate(site):
    for files in site.hosts.values():
        assert files.ca.read_bytes() == site.ca_certificate.read_bytes()
        assert files.ca.parent == files.key.parent == files.certificate.parent


def test_describe_gives_what_renewal_needs(site):
    robot = certificate(site.hosts['robot'].certificate)
    lines = describe(robot, now=NOW + datetime.timedelta(days=30))
    text = '\n'.join(lines)
    assert 'CN:         robot' in text and 'role:       robot' in text
    assert 'SANs:       robot.lan, 10.0.0.2, 127.0.0.1' in text
    assert 'issuer:     CN=Trial site CA (make_certs site)' in text
    assert 'not after:  2027-04-04 09:25 UTC' in text
    assert lines[-1] == 'days left:  60.0'
    assert describe(robot, now=NOW + datetime.timedelta(days=100))[-1] == 'days left:  0 (expired 10.0 days ago)'


@pytest.mark.parametrize('san', ['10.1.2.3', '172.16.0.9', '192.168.1.20', '127.0.0.1', '::1', 'fd12::5',
                                 'robot', 'robot.internal', 'Robot.Lan', 'catheter.local', 'robot.home.arpa'])
def test_private_sans_are_accepted(san):
    check_private_san(san)


@pytest.mark.parametrize('san', ['8.8.8.8', '203.0.114.7', '2001:4860::8888', 'robot.example.com', 'example.org',
                                 'robot.lab', 'lan.com', '0.0.0.0', '224.0.0.1', 'bad_name', '', 'a..lan'])
def test_sans_a_public_ca_could_sign_or_no_name_are_refused(san):
    with pytest.raises(ValueError, match=rf"^--san '{san}'"):
        check_private_san(san)


def test_a_request_with_a_public_san_writes_nothing(tmp_path):
    with pytest.raises(ValueError, match=r"^--san 'robot.example.com': a public CA could sign"):
        make_request(tmp_path, 'robot', ['10.0.0.2', 'robot.example.com'])
    assert list(tmp_path.iterdir()) == []


def test_signing_checks_the_requests_sans_again(tmp_path):
    # a request made with another tool may carry any name
    make_ca(tmp_path / 'ca', 'site CA')
    key = ec.generate_private_key(ec.SECP256R1())
    request = (x509.CertificateSigningRequestBuilder()
               .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, 'robot')]))
               .add_extension(x509.SubjectAlternativeName([x509.DNSName('robot.example.com')]), critical=False)
               .sign(key, hashes.SHA256()))
    (tmp_path / 'robot.csr').write_bytes(request.public_bytes(serialization.Encoding.PEM))
    with pytest.raises(ValueError, match=r"^--san 'robot.example.com'"):
        sign_request(tmp_path / 'ca', tmp_path / 'robot.csr', tmp_path / 'robot.crt')
    assert not (tmp_path / 'robot.crt').exists()


@pytest.mark.parametrize('days', [0, -1, MAX_HOST_DAYS + 1, 1.5, True])
def test_a_lifetime_out_of_range_is_refused(tmp_path, days):
    make_ca(tmp_path / 'ca', 'site CA')
    _, request = make_request(tmp_path, 'robot', ['10.0.0.2'])
    with pytest.raises(ValueError, match=rf'^--days {days!r}: expected a whole number of days from 1 to 397'):
        sign_request(tmp_path / 'ca', request, tmp_path / 'robot.crt', days=days)


def test_the_longest_lifetime_is_397_days(tmp_path):
    make_ca(tmp_path / 'ca', 'site CA', now=NOW)
    _, request = make_request(tmp_path, 'robot', ['10.0.0.2'])
    cert = sign_request(tmp_path / 'ca', request, tmp_path / 'robot.crt', days=MAX_HOST_DAYS, now=NOW)
    assert cert.not_valid_after_utc - cert.not_valid_before_utc == datetime.timedelta(days=397)


def test_a_certificate_may_not_outlive_its_ca(tmp_path):
    make_ca(tmp_path / 'ca', 'site CA', days=30, now=NOW)
    _, request = make_request(tmp_path, 'robot', ['10.0.0.2'])
    with pytest.raises(ValueError, match=r'^--days 90: the certificate would outlive the CA'):
        sign_request(tmp_path / 'ca', request, tmp_path / 'robot.crt', now=NOW)


def test_nothing_is_overwritten(tmp_path):
    make_ca(tmp_path / 'ca', 'site CA')
    before = (tmp_path / 'ca' / 'ca.key').read_bytes()
    with pytest.raises(FileExistsError, match=r"^--dir '.*': ca.key exists already; refusing to overwrite"):
        make_ca(tmp_path / 'ca', 'site CA')
    assert (tmp_path / 'ca' / 'ca.key').read_bytes() == before
    _, request = make_request(tmp_path, 'robot', ['10.0.0.2'])
    with pytest.raises(FileExistsError, match=r"^--dir '.*': robot.key exists already"):
        make_request(tmp_path, 'robot', ['10.0.0.2'])
    sign_request(tmp_path / 'ca', request, tmp_path / 'robot.crt')
    with pytest.raises(FileExistsError, match=r"^--out '.*': robot.crt exists already"):
        sign_request(tmp_path / 'ca', request, tmp_path / 'robot.crt')


def test_an_encrypted_ca_key_needs_its_passphrase(tmp_path):
    make_ca(tmp_path / 'ca', 'site CA', passphrase=b'correct horse')
    assert 'BEGIN ENCRYPTED PRIVATE KEY' in (tmp_path / 'ca' / 'ca.key').read_text()
    _, request = make_request(tmp_path, 'robot', ['10.0.0.2'])
    with pytest.raises(ValueError, match=r"^--ca '.*': ca.key is encrypted \(give --passphrase-file\)"):
        sign_request(tmp_path / 'ca', request, tmp_path / 'robot.crt')
    with pytest.raises(ValueError, match=r"^--ca '.*': ca.key is no PEM private key, or the passphrase is wrong"):
        sign_request(tmp_path / 'ca', request, tmp_path / 'robot.crt', passphrase=b'wrong')
    sign_request(tmp_path / 'ca', request, tmp_path / 'robot.crt', passphrase=b'correct horse')


def test_bad_names_and_roles_are_refused(tmp_path):
    with pytest.raises(ValueError, match=r"^--name '../robot'"):
        make_request(tmp_path, '../robot', [])
    with pytest.raises(ValueError, match=r"^--name '  ': the CA needs a name"):
        make_ca(tmp_path, '  ')
    make_ca(tmp_path / 'ca', 'site CA')
    _, request = make_request(tmp_path, 'robot', [])
    with pytest.raises(ValueError, match=r"^--role 'admin'"):
        sign_request(tmp_path / 'ca', request, tmp_path / 'robot.crt', role='admin')
    with pytest.raises(ValueError, match=r"^--csr '.*': no PEM certificate signing request"):
        sign_request(tmp_path / 'ca', tmp_path / 'robot.key', tmp_path / 'robot.crt')


def test_parse_hosts():
    assert parse_hosts(['robot=10.0.0.2,robot.lan', 'viewer']) == {'robot': ['10.0.0.2', 'robot.lan'],
                                                                  'viewer': []}
    with pytest.raises(ValueError, match=r"^--hosts 'robot=10.0.0.3': robot given twice"):
        parse_hosts(['robot=10.0.0.2', 'robot=10.0.0.3'])
    with pytest.raises(ValueError, match=r"^--name ''"):
        parse_hosts(['=10.0.0.2'])


def test_a_site_with_a_bad_host_writes_nothing(tmp_path):
    with pytest.raises(ValueError, match=r"^--san 'robot.example.com'"):
        make_site(tmp_path, {'operator': ['10.0.0.1'], 'robot': ['robot.example.com']})
    with pytest.raises(ValueError, match=r"^--hosts 'ca': the CA's folder"):
        make_site(tmp_path, {'ca': []})
    assert list(tmp_path.iterdir()) == []

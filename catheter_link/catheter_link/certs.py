"""make_certs: a site's CA and its hosts' certificates for the operator link (no rclpy).

The procedure a lab follows (catheter_link/README.md, Certificates): an
offline site CA (``ca``); on each host a key that never leaves it and a
signing request (``request``); the request signed on the offline machine
(``sign``); only the certificate copied back. ``show`` prints what renewal
needs; ``site`` does all of it in one folder, for a trial or a test. The
cryptography is the ``cryptography`` package's: EC P-256 keys, PEM PKCS#8,
every file created 0600.
"""

import argparse
import dataclasses
import datetime
import ipaddress
import os
import re
import sys
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from catheter_common.tls import as_utc, common_name, identity_of

#: A site CA's lifetime: long enough that re-issuing every host is rare, short enough that a key lost on a
#: retired offline machine stops mattering in time.
CA_DAYS = 5 * 365
#: A host certificate's lifetime by default (renewed before it ends).
HOST_DAYS = 90
#: The longest a host certificate may live: the public CAs' limit (the CA/Browser Forum's), so that no host
#: key serves longer than a web server's may.
MAX_HOST_DAYS = 397
#: The roles ``sign --role`` records in the subject's organizational unit (what the holder is for; the
#: link's access control keys on the common name).
ROLES = ('robot', 'operator', 'viewer')
#: DNS suffixes no public CA signs (RFC 8375's home.arpa, RFC 6762's local, ICANN's reserved internal, and
#: the customary lan): the connecting side of Zenoh trusts the public web roots too, so a host's name must
#: be one that no public CA would sign.
PRIVATE_SUFFIXES = ('.internal', '.lan', '.local', '.home.arpa')
#: How far a certificate's start is set back, so a host whose clock is a little behind the offline
#: machine's accepts it at once (the lifetime counts from there).
BACKDATE = datetime.timedelta(minutes=5)
CA_KEY, CA_CERTIFICATE = 'ca.key', 'ca.crt'
#: The CA's name in a site ``make_site`` makes.
TRIAL_CA_NAME = 'Trial site CA (make_certs site)'

_LABEL = re.compile(r'^[a-z0-9]([a-z0-9-]{0,61}[a-z0-9])?$')
_COMMON_NAME = re.compile(r'^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$')


@dataclasses.dataclass(frozen=True)
class HostFiles:
    """A host's folder as ``make_site`` leaves it: its key, certificate, request and the site's ca.crt."""

    key: Path
    certificate: Path
    ca: Path
    request: Path


@dataclasses.dataclass(frozen=True)
class SiteFiles:
    """What ``make_site`` wrote: the CA's key and certificate, and each host's files by name."""

    ca_key: Path
    ca_certificate: Path
    hosts: dict


# -- checks -------------------------------------------------------------------------------------


def check_common_name(name):
    """``name`` if it can be a host's common name (and the stem of its files), else ValueError."""
    if not isinstance(name, str) or not _COMMON_NAME.match(name):
        raise ValueError(f'--name {name!r}: expected 1 to 64 letters, digits, dots, hyphens or underscores, '
                         'starting with a letter or digit (it names the files and the link allows it)')
    return name


def check_private_san(value):
    """``value`` as an x509 GeneralName if no public CA could sign it, else ValueError naming ``--san``.

    Accepted: an IP address in a private or loopback range, a single-label DNS
    name, or one under PRIVATE_SUFFIXES.
    """
    text = str(value).strip()
    try:
        address = ipaddress.ip_address(text)
    except ValueError:
        address = None
    if address is not None:
        if not (address.is_private or address.is_loopback) or address.is_unspecified or address.is_multicast:
            raise ValueError(f'--san {text!r}: a public address; give a private or loopback one '
                             '(10/8, 172.16/12, 192.168/16, 127/8, fc00::/7, ::1)')
        return x509.IPAddress(address)
    name = text.lower().rstrip('.')
    labels = name.split('.')
    if not name or not all(_LABEL.match(label) for label in labels):
        raise ValueError(f'--san {text!r}: neither an IP address nor a DNS name')
    if len(labels) > 1 and not name.endswith(PRIVATE_SUFFIXES):
        raise ValueError(f'--san {text!r}: a public CA could sign this name, and Zenoh\'s connecting side '
                         'trusts the public roots too; give a private address, a single label, or a name '
                         f'under {", ".join(PRIVATE_SUFFIXES)}')
    return x509.DNSName(name)


def check_days(days, maximum, option='--days'):
    """``days`` as an int in 1 .. ``maximum``, else ValueError naming ``option``."""
    if isinstance(days, bool) or not isinstance(days, int) or not 1 <= days <= maximum:
        raise ValueError(f'{option} {days!r}: expected a whole number of days from 1 to {maximum}')
    return days


# -- the subcommands' functions -----------------------------------------------------------------


def make_ca(directory, name, days=CA_DAYS, now=None, passphrase=None):
    """Write ``directory``/ca.key (EC P-256, 0600) and ca.crt, a self-signed site CA named ``name``
    (pathlen 0: it signs hosts, never another CA); ``(key path, certificate path)``.

    Refuses (FileExistsError) if either file exists. ``passphrase`` (bytes)
    encrypts the key.
    """
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f'--name {name!r}: the CA needs a name (such as "Vascular lab site CA")')
    check_days(days, 100 * 365)
    directory = Path(directory)
    key_path, certificate_path = directory / CA_KEY, directory / CA_CERTIFICATE
    _refuse_existing(key_path, certificate_path)
    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name.strip())])
    start = as_utc(now) - BACKDATE
    certificate = (
        x509.CertificateBuilder()
        .subject_name(subject).issuer_name(subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start).not_valid_after(start + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(_key_usage(key_cert_sign=True, crl_sign=True), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    directory.mkdir(mode=0o700, parents=True, exist_ok=True)  # a new folder: its owner alone
    _write_new(key_path, _key_pem(key, passphrase))
    _write_new(certificate_path, certificate.public_bytes(serialization.Encoding.PEM))
    return key_path, certificate_path


def make_request(directory, name, sans=()):
    """Write ``directory``/<name>.key (EC P-256, 0600: it never leaves the host) and <name>.csr, a signing
    request for the common name ``name`` with the SANs ``sans`` (each checked by check_private_san);
    ``(key path, request path)``. Refuses (FileExistsError) if either exists."""
    check_common_name(name)
    alternatives = [check_private_san(san) for san in sans]
    directory = Path(directory)
    key_path, request_path = directory / f'{name}.key', directory / f'{name}.csr'
    _refuse_existing(key_path, request_path)
    key = ec.generate_private_key(ec.SECP256R1())
    builder = x509.CertificateSigningRequestBuilder().subject_name(
        x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
    if alternatives:
        builder = builder.add_extension(x509.SubjectAlternativeName(alternatives), critical=False)
    request = builder.sign(key, hashes.SHA256())
    directory.mkdir(mode=0o700, parents=True, exist_ok=True)  # a new folder: its owner alone
    _write_new(key_path, _key_pem(key, None))
    _write_new(request_path, request.public_bytes(serialization.Encoding.PEM))
    return key_path, request_path


def sign_request(ca_directory, request_path, out_path, days=HOST_DAYS, role=None, now=None, passphrase=None):
    """Sign the request at ``request_path`` with the CA in ``ca_directory``; write the certificate to
    ``out_path`` (refusing to overwrite) and return it (an x509.Certificate).

    Its SANs are the request's (checked again: a request made elsewhere may
    carry anything), its common name the request's (what the link's access
    control keys on); extendedKeyUsage serverAuth and clientAuth (each host is
    both ends of the link), keyUsage digitalSignature, CA:false.
    """
    check_days(days, MAX_HOST_DAYS)
    if role is not None and role not in ROLES:
        raise ValueError(f'--role {role!r}: expected one of {list(ROLES)}')
    ca_key, ca_certificate = _load_ca(Path(ca_directory), passphrase)
    request = _load_request(Path(request_path))
    name = request.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    name = check_common_name(name[0].value if name else '')
    try:
        requested = request.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        requested = []
    alternatives = [check_private_san(_general_name_text(general)) for general in requested]
    start = as_utc(now) - BACKDATE
    end = start + datetime.timedelta(days=days)
    if end > ca_certificate.not_valid_after_utc:
        raise ValueError(f'--days {days}: the certificate would outlive the CA (which ends '
                         f'{ca_certificate.not_valid_after_utc:%Y-%m-%d}): fewer days, or a new CA')
    subject = [x509.NameAttribute(NameOID.COMMON_NAME, name)]
    if role is not None:
        subject.insert(0, x509.NameAttribute(NameOID.ORGANIZATIONAL_UNIT_NAME, role))
    builder = (
        x509.CertificateBuilder()
        .subject_name(x509.Name(subject)).issuer_name(ca_certificate.subject)
        .public_key(request.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start).not_valid_after(end)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(_key_usage(digital_signature=True), critical=True)
        .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                       critical=False)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(request.public_key()), critical=False)
        .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
    )
    if alternatives:
        builder = builder.add_extension(x509.SubjectAlternativeName(alternatives), critical=False)
    certificate = builder.sign(ca_key, hashes.SHA256())
    out_path = Path(out_path)
    _refuse_existing(out_path, option='--out')
    _write_new(out_path, certificate.public_bytes(serialization.Encoding.PEM))
    return certificate


def describe(certificate, now=None):
    """The lines ``show`` prints: CN, SANs, issuer, dates and days left of an x509.Certificate."""
    identity = identity_of(certificate)
    days_left = (identity.not_after - as_utc(now)).total_seconds() / 86400
    roles = certificate.subject.get_attributes_for_oid(NameOID.ORGANIZATIONAL_UNIT_NAME)
    lines = [f'CN:         {identity.common_name}']
    if roles:
        lines.append(f'role:       {roles[0].value}')
    lines += [
        f'SANs:       {", ".join(identity.san_names) or "none (it can be a client only)"}',
        f'issuer:     {certificate.issuer.rfc4514_string()}',
        f'not before: {certificate.not_valid_before_utc:%Y-%m-%d %H:%M} UTC',
        f'not after:  {identity.not_after:%Y-%m-%d %H:%M} UTC',
        f'days left:  {days_left:.1f}' if days_left > 0 else f'days left:  0 (expired {-days_left:.1f} days ago)',
    ]
    return lines


def load_certificate(path, option='FILE'):
    """The first certificate of a PEM file, else ValueError naming ``option``."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f"{option} '{path}': cannot be read ({exc.strerror})") from None
    try:
        return x509.load_pem_x509_certificate(data)
    except ValueError:
        raise ValueError(f"{option} '{path}': no PEM certificate in it") from None


def make_site(directory, hosts, days=HOST_DAYS, now=None):
    """A whole site in ``directory`` for a trial or a test: the CA in ``directory``/ca, and each host of
    ``hosts`` (name -> its SANs, a sequence or one string) in ``directory``/<name>/ with its key, request,
    certificate and a copy of ca.crt. ``now`` dates everything (an expired site for a test); a host named
    after a role gets that role. Returns SiteFiles. A real site keeps the CA offline instead.
    """
    directory = Path(directory)
    if not hosts:
        raise ValueError('--hosts: at least one host (NAME or NAME=SAN,SAN...)')
    hosts = {name: [sans] if isinstance(sans, str) else list(sans or ()) for name, sans in hosts.items()}
    for name, sans in hosts.items():  # all of them before anything is written: no half-made site
        check_common_name(name)
        if name == 'ca':
            raise ValueError("--hosts 'ca': the CA's folder; name the host otherwise")
        for san in sans:
            check_private_san(san)
    ca_directory = directory / 'ca'
    ca_key, ca_certificate = make_ca(ca_directory, TRIAL_CA_NAME, now=now)
    site = {}
    for name, sans in hosts.items():
        host_directory = directory / name
        key, request = make_request(host_directory, name, sans)
        certificate = host_directory / f'{name}.crt'
        sign_request(ca_directory, request, certificate, days=days, role=name if name in ROLES else None, now=now)
        ca_copy = host_directory / CA_CERTIFICATE
        _write_new(ca_copy, ca_certificate.read_bytes())
        site[name] = HostFiles(key=key, certificate=certificate, ca=ca_copy, request=request)
    return SiteFiles(ca_key=ca_key, ca_certificate=ca_certificate, hosts=site)


def parse_hosts(specs):
    """``['robot=10.0.0.2,robot.lan', 'viewer']`` -> ``{'robot': ['10.0.0.2', 'robot.lan'], 'viewer': []}``."""
    hosts = {}
    for spec in specs:
        name, _, sans = spec.partition('=')
        check_common_name(name)
        if name in hosts:
            raise ValueError(f'--hosts {spec!r}: {name} given twice')
        hosts[name] = [san for san in sans.split(',') if san]
    return hosts


# -- the command line ---------------------------------------------------------------------------


def build_parser():
    parser = argparse.ArgumentParser(
        prog='make_certs',
        description='Certificates for the operator link: an offline site CA, a key and request on each host, '
                    'the request signed offline, only the .crt copied back (catheter_link/README.md).')
    commands = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')

    ca = commands.add_parser('ca', help='make the offline site CA (DIR/ca.key, DIR/ca.crt)',
                             description='An offline site CA: EC P-256, self-signed, CA:true pathlen 0. '
                                         'ca.key never leaves the offline machine.')
    ca.add_argument('--dir', required=True, type=Path, help='where to write ca.key and ca.crt (not overwritten)')
    ca.add_argument('--name', required=True, help='the CA\'s common name, such as "Vascular lab site CA"')
    ca.add_argument('--days', type=int, default=CA_DAYS,
                    help=f'lifetime (default {CA_DAYS}, 5 years: a new CA means re-issuing every host, so it '
                         'is rare, and a key forgotten on a retired machine stops mattering in time)')
    ca.add_argument('--passphrase-file', type=Path, help='encrypt ca.key with the first line of this file')

    request = commands.add_parser('request', help='on a host: its key and a signing request',
                                  description='On the host itself: DIR/<CN>.key (0600, never leaves the host) '
                                              'and DIR/<CN>.csr to take to the offline machine.')
    request.add_argument('--dir', required=True, type=Path, help='where to write <CN>.key and <CN>.csr')
    request.add_argument('--name', required=True, help="the host's common name (the link's allowed names)")
    request.add_argument('--san', nargs='*', default=[], metavar='NAME_OR_IP',
                         help='the names and addresses others reach it by: private addresses, single labels, '
                              f'or names under {", ".join(PRIVATE_SUFFIXES)} (none: a client only)')

    sign = commands.add_parser('sign', help='on the offline machine: sign a request',
                               description='Sign a request with the site CA: serverAuth+clientAuth, '
                                           'the request\'s CN and SANs.')
    sign.add_argument('--ca', required=True, type=Path, help='the CA\'s folder (ca.key, ca.crt)')
    sign.add_argument('--csr', required=True, type=Path, help='the host\'s request')
    sign.add_argument('--out', required=True, type=Path, help='the certificate to write (not overwritten)')
    sign.add_argument('--days', type=int, default=HOST_DAYS,
                      help=f'lifetime (default {HOST_DAYS}, at most {MAX_HOST_DAYS})')
    sign.add_argument('--role', choices=ROLES, help='recorded in the subject (OU)')
    sign.add_argument('--passphrase-file', type=Path, help='the passphrase of an encrypted ca.key')

    show = commands.add_parser('show', help="a certificate's CN, SANs, issuer, dates and days left")
    show.add_argument('file', type=Path, metavar='FILE')

    site = commands.add_parser('site', help='a whole site in one folder, for a trial or a test',
                               description='The CA in DIR/ca and each host in DIR/<name>/. A real site keeps '
                                           'the CA on an offline machine and makes each key on its host.')
    site.add_argument('dir', type=Path, metavar='DIR')
    site.add_argument('--hosts', nargs='+', required=True, metavar='NAME[=SAN,...]',
                      help='each host, such as robot=10.0.0.2 operator=10.0.0.1 viewer')
    site.add_argument('--days', type=int, default=HOST_DAYS,
                      help=f'the hosts\' lifetime (default {HOST_DAYS}, at most {MAX_HOST_DAYS})')
    return parser


def main(argv=None):
    """The ``make_certs`` entry point; exit code 2 with one line naming the argument on bad input."""
    options = build_parser().parse_args(argv)
    try:
        _run(options)
    except (ValueError, FileExistsError) as exc:
        print(f'make_certs {options.command}: error: {exc}', file=sys.stderr)
        return 2
    return 0


def _run(options):
    if options.command == 'ca':
        key, certificate = make_ca(options.dir, options.name, options.days,
                                   passphrase=_passphrase(options.passphrase_file))
        print(f'wrote {key} (keep it on this offline machine) and {certificate} (copy it to every host)')
    elif options.command == 'request':
        key, request = make_request(options.dir, options.name, options.san)
        print(f'wrote {key} (it stays on this host) and {request} (take it to the offline machine to sign)')
    elif options.command == 'sign':
        certificate = sign_request(options.ca, options.csr, options.out, options.days, options.role,
                                   passphrase=_passphrase(options.passphrase_file))
        print('\n'.join(describe(certificate)))
        print(f'wrote {options.out} (copy it and ca.crt back to the host)')
    elif options.command == 'show':
        print('\n'.join(describe(load_certificate(options.file))))
    elif options.command == 'site':
        site = make_site(options.dir, parse_hosts(options.hosts), options.days)
        for name, files in site.hosts.items():
            print(f'{name}: {files.certificate}')
            print('  ' + '\n  '.join(describe(load_certificate(files.certificate))))
        print(f'CA: {site.ca_key} and {site.ca_certificate}. A trial only: a real site keeps the CA on an '
              'offline machine and makes each host\'s key on that host.')


# -- files --------------------------------------------------------------------------------------


def _key_usage(digital_signature=False, key_cert_sign=False, crl_sign=False):
    return x509.KeyUsage(digital_signature=digital_signature, content_commitment=False, key_encipherment=False,
                         data_encipherment=False, key_agreement=False, key_cert_sign=key_cert_sign,
                         crl_sign=crl_sign, encipher_only=False, decipher_only=False)


def _key_pem(key, passphrase):
    encryption = (serialization.BestAvailableEncryption(passphrase) if passphrase
                  else serialization.NoEncryption())  # a host's link starts unattended
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, encryption)


def _refuse_existing(*paths, option='--dir'):
    for path in paths:
        if path.exists():
            raise FileExistsError(f"{option} '{path.parent}': {path.name} exists already; refusing to overwrite "
                                  'it (move it away first)')


def _write_new(path, data):
    """Create ``path`` 0600 (from the start: never readable by others, even briefly) and write ``data``."""
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(descriptor, 'wb') as stream:
        stream.write(data)


def _passphrase(path):
    if path is None:
        return None
    try:
        lines = Path(path).read_bytes().splitlines()
    except OSError as exc:
        raise ValueError(f"--passphrase-file '{path}': cannot be read ({exc.strerror})") from None
    if not lines or not lines[0]:
        raise ValueError(f"--passphrase-file '{path}': its first line is empty")
    return lines[0]


def _load_ca(directory, passphrase):
    key_path, certificate_path = directory / CA_KEY, directory / CA_CERTIFICATE
    for path in (key_path, certificate_path):
        if not path.is_file():
            raise ValueError(f"--ca '{directory}': no {path.name} in it (make_certs ca makes both)")
    try:
        key = serialization.load_pem_private_key(key_path.read_bytes(), password=passphrase)
    except TypeError:
        raise ValueError(f"--ca '{directory}': {CA_KEY} is encrypted (give --passphrase-file), or it is not "
                         'and a passphrase was given') from None
    except ValueError:
        raise ValueError(f"--ca '{directory}': {CA_KEY} is no PEM private key, or the passphrase is "
                         'wrong') from None
    certificate = load_certificate(certificate_path, option='--ca')
    if key.public_key().public_bytes(serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo) \
            != certificate.public_key().public_bytes(serialization.Encoding.DER,
                                                     serialization.PublicFormat.SubjectPublicKeyInfo):
        raise ValueError(f"--ca '{directory}': {CA_KEY} is not the key of {CA_CERTIFICATE} "
                         f'({common_name(certificate)!r})')
    return key, certificate


def _load_request(path):
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"--csr '{path}': cannot be read ({exc.strerror})") from None
    try:
        request = x509.load_pem_x509_csr(data)
    except ValueError:
        raise ValueError(f"--csr '{path}': no PEM certificate signing request in it") from None
    if not request.is_signature_valid:
        raise ValueError(f"--csr '{path}': its signature is not valid (damaged, or altered)")
    return request


def _general_name_text(general):
    if isinstance(general, (x509.DNSName, x509.IPAddress)):
        return str(general.value)
    raise ValueError(f'--csr: a SAN of a kind the link does not use ({general!r}); only DNS names and IPs')


if __name__ == '__main__':
    sys.exit(main())

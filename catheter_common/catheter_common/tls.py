"""Whether TLS material is usable, and the ssl contexts made from it (no rclpy).

The operator link and the console run TLS 1.3 with mutual authentication.
A node given a CA, a certificate and a key checks them at start with
``check_tls_files`` and refuses to run on anything the handshake would
reject later, or that should never be used (a key others can read): the
ValueError's message starts with the setting's name (kept apart too, as
``setting`` and ``detail``; the node turns it into a ConfigurationError, so
the process exits 2 naming the parameter). The
parsing and the signature checks are the ``cryptography`` package's; the
contexts are Python's ``ssl``.
"""

import dataclasses
import datetime
import os
import ssl
import stat

from cryptography import x509
from cryptography.exceptions import InvalidSignature, UnsupportedAlgorithm
from cryptography.hazmat.primitives import serialization
from cryptography.x509.oid import NameOID

#: The three files of a TLS identity, the keys of ``check_tls_files``'s ``names``.
ROLES = ('ca', 'certificate', 'key')
#: The setting names of the files when a caller names none.
DEFAULT_NAMES = {role: role for role in ROLES}


class TlsMaterialError(ValueError):
    """A CA, certificate or key file that cannot be used; the message is its setting's name, then ``detail``."""

    def __init__(self, setting, detail):
        super().__init__(f'{setting}{detail}')
        self.setting = setting
        self.detail = detail  # "'<path>': what is wrong" or ": what is wrong"


@dataclasses.dataclass(frozen=True)
class TlsIdentity:
    """What a checked certificate says about its holder."""

    common_name: str
    dns_names: tuple
    ip_addresses: tuple
    not_after: datetime.datetime

    @property
    def san_names(self):
        """The subject alternative names, DNS names then addresses, as text."""
        return self.dns_names + tuple(str(address) for address in self.ip_addresses)


def check_tls_files(ca, certificate, key, names=None, now=None):
    """Check that ``certificate`` and ``key`` make an identity that ``ca`` vouches for; its TlsIdentity.

    ``names`` maps 'ca', 'certificate' and 'key' to the setting that gave each
    file (``{'ca': 'tls_ca', ...}``); ``now`` (aware datetime) is for tests.
    Raises TlsMaterialError (a ValueError), its message starting with that
    setting's name: a file missing or unreadable, a key that group or others
    may read or write, a certificate out of its dates, one the CA did not sign,
    a key that is not the certificate's, a CA file that holds no CA, a CA's
    certificate given as the host's.
    """
    names = _names(names)
    now = as_utc(now)
    ca_certificates = _read_ca(ca, names['ca'], now)
    leaf = _read_certificate(certificate, names['certificate'], now)
    private_key = _read_key(key, names['key'])
    if not any(_issued_by(leaf, issuer) for issuer in ca_certificates):
        subjects = '; '.join(issuer.subject.rfc4514_string() for issuer in ca_certificates)
        raise TlsMaterialError(
            names['certificate'], f" '{certificate}': not signed by the CA of {names['ca']} '{ca}' "
            f'(issuer {leaf.issuer.rfc4514_string()}, CA {subjects})')
    if _public_bytes(private_key.public_key()) != _public_bytes(leaf.public_key()):
        raise TlsMaterialError(
            names['key'], f" '{key}': not the key of {names['certificate']} '{certificate}' "
            f'(CN {common_name(leaf)!r}): a key and its certificate come from the same request')
    return identity_of(leaf)


def identity_of(certificate):
    """The TlsIdentity of an x509.Certificate (its dates not checked)."""
    dns_names, ip_addresses = (), ()
    try:
        alternatives = certificate.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
        dns_names = tuple(alternatives.get_values_for_type(x509.DNSName))
        ip_addresses = tuple(alternatives.get_values_for_type(x509.IPAddress))
    except x509.ExtensionNotFound:
        pass
    return TlsIdentity(common_name(certificate), dns_names, ip_addresses, certificate.not_valid_after_utc)


def common_name(certificate):
    """The subject's common name of an x509.Certificate, '' if it has none."""
    attributes = certificate.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return attributes[0].value if attributes else ''


def peer_common_name(ssl_object):
    """The common name of the certificate the peer of an SSLSocket/SSLObject presented, or None."""
    peer = ssl_object.getpeercert()
    for relative_name in (peer or {}).get('subject', ()):
        for attribute, value in relative_name:
            if attribute == 'commonName':
                return value
    return None


def server_ssl_context(ca, certificate, key, require_client_certificate=True, names=None):
    """A TLS 1.3 server context presenting ``certificate``; with ``require_client_certificate`` a client
    must present one that ``ca`` signed (mutual authentication), else none is asked for.

    The files are checked first (``check_tls_files``: the same errors, naming ``names``' settings).
    """
    check_tls_files(ca, certificate, key, names)
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
    context.minimum_version = ssl.TLSVersion.TLSv1_3
    context.load_cert_chain(str(certificate), str(key))
    if require_client_certificate:
        context.load_verify_locations(cafile=str(ca))
        context.verify_mode = ssl.CERT_REQUIRED
    else:
        context.verify_mode = ssl.CERT_NONE
    return context


def client_ssl_context(ca, certificate=None, key=None, names=None):
    """A TLS 1.3 client context that trusts ``ca`` alone (not the system's web roots) and checks the
    server's name against its certificate; presents ``certificate`` and ``key`` if given (mutual TLS).

    The files are checked first (``check_tls_files``, or the CA alone without a certificate).
    """
    names = _names(names)
    if (certificate is None) != (key is None):
        missing = 'key' if key is None else 'certificate'
        raise TlsMaterialError(names[missing], ': not set, and a client certificate needs both '
                               f"{names['certificate']} and {names['key']}")
    if certificate is None:
        _read_ca(ca, names['ca'], as_utc(None))
    else:
        check_tls_files(ca, certificate, key, names)
    context = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)  # check_hostname and CERT_REQUIRED by default
    context.minimum_version = ssl.TLSVersion.TLSv1_3
    context.load_verify_locations(cafile=str(ca))
    if certificate is not None:
        context.load_cert_chain(str(certificate), str(key))
    return context


# -- the checks ---------------------------------------------------------------------------------


def _names(names):
    names = dict(DEFAULT_NAMES if names is None else names)
    missing = [role for role in ROLES if role not in names]
    if missing:
        raise ValueError(f'names: no setting name for {missing} (expected keys {list(ROLES)})')
    return names


def as_utc(now):
    """``now`` (an aware datetime) in UTC; None: the present."""
    if now is None:
        return datetime.datetime.now(datetime.timezone.utc)
    if now.tzinfo is None:
        raise ValueError(f'now: {now} has no time zone (expected an aware datetime)')
    return now.astimezone(datetime.timezone.utc)


def _read_bytes(path, name):
    """The contents of the file at ``path`` and its mode (of the file read: no second lookup)."""
    if path is None or str(path) == '':
        raise TlsMaterialError(name, ': not set (expected the path of a PEM file)')
    try:
        with open(path, 'rb') as stream:
            return stream.read(), os.fstat(stream.fileno()).st_mode
    except FileNotFoundError:
        raise TlsMaterialError(name, f" '{path}': no such file") from None
    except IsADirectoryError:
        raise TlsMaterialError(name, f" '{path}': a directory, not a PEM file") from None
    except OSError as exc:
        raise TlsMaterialError(name, f" '{path}': cannot be read ({exc.strerror})") from None


def _load_certificates(path, name):
    data, _ = _read_bytes(path, name)
    try:
        certificates = x509.load_pem_x509_certificates(data)
    except ValueError:
        certificates = []
    if not certificates:
        raise TlsMaterialError(name, f" '{path}': no PEM certificate in it")
    return certificates


def _check_dates(certificate, path, name, now):
    not_before, not_after = certificate.not_valid_before_utc, certificate.not_valid_after_utc
    dates = f'valid from {not_before:%Y-%m-%d %H:%M} to {not_after:%Y-%m-%d %H:%M} UTC'
    if now > not_after:
        raise TlsMaterialError(name, f" '{path}': expired ({dates}, now {now:%Y-%m-%d %H:%M} UTC)")
    if now < not_before:
        raise TlsMaterialError(name, f" '{path}': not yet valid ({dates}, now {now:%Y-%m-%d %H:%M} UTC; "
                                     'is this clock right?)')


def _is_ca(certificate):
    try:
        return certificate.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    except x509.ExtensionNotFound:
        return False


def _read_ca(path, name, now):
    certificates = _load_certificates(path, name)
    for certificate in certificates:
        if not _is_ca(certificate):
            raise TlsMaterialError(
                name, f" '{path}': {certificate.subject.rfc4514_string()} is not a CA (no basicConstraints "
                'CA:true): give the site CA\'s ca.crt')
        _check_dates(certificate, path, name, now)
    return certificates


def _read_certificate(path, name, now):
    certificate = _load_certificates(path, name)[0]  # the holder's; any that follow are a chain
    if _is_ca(certificate):
        # TLS libraries refuse a CA's certificate as a host's (rustls does), so refuse it at start
        raise TlsMaterialError(name, f" '{path}': a CA's certificate ({certificate.subject.rfc4514_string()}), "
                                     "not a host's: give the host's <CN>.crt that make_certs sign wrote")
    _check_dates(certificate, path, name, now)
    return certificate


def _read_key(path, name):
    data, mode = _read_bytes(path, name)
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise TlsMaterialError(name, f" '{path}': group or others may read or write it "
                                     f'(mode {stat.S_IMODE(mode):04o}): chmod 600 {path}')
    try:
        return serialization.load_pem_private_key(data, password=None)
    except TypeError:
        raise TlsMaterialError(name, f" '{path}': encrypted, and a node starts unattended "
                                     '(a host key is stored unencrypted, mode 0600)') from None
    except (ValueError, UnsupportedAlgorithm):
        raise TlsMaterialError(name, f" '{path}': no PEM private key in it") from None


def _issued_by(certificate, issuer):
    try:
        certificate.verify_directly_issued_by(issuer)
    except (ValueError, TypeError, InvalidSignature):
        return False
    return True


def _public_bytes(public_key):
    return public_key.public_bytes(serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo)


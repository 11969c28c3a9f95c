"""Who may open the console: the token, TLS, the Host and Origin checks, and the bind address (no rclpy).

On the loopback interface (the default, ``127.0.0.1``) only programs of
this machine reach the page, and a token and TLS are optional. Any other
address needs a token and TLS (HTTPS and wss: the token must not cross a
network in clear), and then every request without the token, HTTP or
websocket, is refused (403). The token comes as ``?token=...`` in the URL
the operator opens once, or as the cookie the page's first answer sets, so
the page's scripts and its websocket carry it without the URL.

The token is a credential: it is read from a file only its owner may read
(``token_file``) or given on the command line, never a ROS parameter (rclpy
publishes every declared parameter's value on ``/parameter_events``, which a
bag may record), and no URL, log line or message of the console holds it.

Two checks hold with or without a token, against another web page in the
operator's browser: a request's ``Host`` must name the console itself
(DNS rebinding gives another name), and a websocket's ``Origin``, when a
browser sends one, must be the console's own page (another page may not
press its buttons).
"""

import hmac
import ipaddress
import os
import stat
from urllib.parse import parse_qs, urlsplit

from catheter_common.tls import TlsMaterialError, server_ssl_context


COOKIE = 'catheter_console_token'
MIN_TOKEN_LENGTH = 8
MAX_TOKEN_FILE = 4096   # bytes: a token file holds one line
LOOPBACK_NAMES = ('localhost', 'localhost.localdomain', 'ip6-localhost')
# the TLS files' roles (catheter_common.tls) -> the console's parameters that give them
TLS_PARAMETERS = {'certificate': 'tls_certificate', 'key': 'tls_key', 'ca': 'tls_ca'}


class AccessError(ValueError):
    """A configuration the console refuses to serve with; names the parameter."""


def is_loopback(host):
    """Whether ``host`` (an address or a name) is this machine's loopback only."""
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host.strip('[]')).is_loopback
    except ValueError:
        return False


def check_token(token, source='token'):
    """Raise AccessError (naming ``source``, never the token itself) unless ``token`` ('' for none) is one."""
    if token and len(token) < MIN_TOKEN_LENGTH:
        raise AccessError(f"parameter '{source}': the token needs at least {MIN_TOKEN_LENGTH} characters")
    if token and any(c.isspace() or c in ';,"' or not c.isprintable() for c in token):
        raise AccessError(f"parameter '{source}': the token may hold no spaces, ';', ',', '\"' or "
                          'unprintable characters')


def check_configuration(host, token, tls=False):
    """Raise AccessError unless ``host``, ``token`` and ``tls`` (whether the console serves HTTPS) may
    serve: a non-loopback host needs a token, then TLS."""
    if not host:
        raise AccessError("parameter 'host': empty (127.0.0.1 serves this machine only)")
    check_token(token)
    if not is_loopback(host) and not token:
        raise AccessError(f"parameter 'token': host {host!r} is not a loopback address, so the console "
                          'needs a token (token_file or --token), or every machine that reaches it could steer')
    if not is_loopback(host) and not tls:
        raise AccessError(f"parameter 'tls_certificate': host {host!r} is not a loopback address, so the "
                          'console serves HTTPS only (tls_certificate, tls_key and tls_ca), or its token '
                          'would cross the network in clear')


def read_token_file(path, name='token_file'):
    """The token in the file ``path`` (its first line), which group and others may not read or write.

    Raises AccessError naming ``name`` (never the file's content): missing, unreadable, readable by
    others, empty, or not a token (check_token).
    """
    path = str(path)
    try:
        with open(path, 'rb') as stream:
            mode = os.fstat(stream.fileno()).st_mode
            if not stat.S_ISREG(mode):
                raise AccessError(f"parameter '{name}' = {path!r}: not a regular file")
            if mode & (stat.S_IRWXG | stat.S_IRWXO):
                raise AccessError(f"parameter '{name}' = {path!r}: group or others may read or write it "
                                  f'(mode {stat.S_IMODE(mode):04o}): chmod 600 {path}')
            data = stream.read(MAX_TOKEN_FILE + 1)
    except FileNotFoundError:
        raise AccessError(f"parameter '{name}' = {path!r}: no such file") from None
    except IsADirectoryError:
        raise AccessError(f"parameter '{name}' = {path!r}: a directory, not a file") from None
    except OSError as exc:
        raise AccessError(f"parameter '{name}' = {path!r}: cannot be read ({exc.strerror})") from None
    if len(data) > MAX_TOKEN_FILE:
        raise AccessError(f"parameter '{name}' = {path!r}: longer than {MAX_TOKEN_FILE} bytes: "
                          'a token file holds the token alone')
    try:
        lines = data.decode('ascii').splitlines()
    except UnicodeDecodeError:
        raise AccessError(f"parameter '{name}' = {path!r}: not ASCII text") from None
    token = lines[0].strip() if lines else ''
    if not token:
        raise AccessError(f"parameter '{name}' = {path!r}: empty (expected the token on its first line)")
    check_token(token, name)
    return token


def tls_context(certificate, key, ca):
    """The console's TLS 1.3 server context, or None when none of the three files is given.

    The files are checked first (``catheter_common.tls.check_tls_files``: present, the key readable by
    its owner alone, the certificate in its dates, signed by ``ca`` and the key's); a browser presents
    no client certificate, so none is asked for. Raises AccessError naming the parameter.
    """
    given = {'certificate': certificate, 'key': key, 'ca': ca}
    if not any(given.values()):
        return None
    for role, value in given.items():
        if not value:
            others = ', '.join(TLS_PARAMETERS[r] for r in given if r != role)
            raise AccessError(f"parameter '{TLS_PARAMETERS[role]}': not set, and TLS needs it with {others}")
    try:
        return server_ssl_context(ca, certificate, key, require_client_certificate=False, names=TLS_PARAMETERS)
    except TlsMaterialError as exc:
        raise AccessError(f"parameter '{exc.setting}'{exc.detail}") from None


def _cookies(header):
    cookies = {}
    for part in (header or '').split(';'):
        name, _, value = part.strip().partition('=')
        if name:
            cookies[name] = value
    return cookies


def request_token(path, cookie_header=None, authorization=None):
    """The token a request carries: ``?token=``, then ``Authorization: Bearer``, then the cookie."""
    query = parse_qs(urlsplit(path).query)
    if query.get('token'):
        return query['token'][0]
    if authorization and authorization.startswith('Bearer '):
        return authorization[len('Bearer '):].strip()
    return _cookies(cookie_header).get(COOKIE)


def token_ok(expected, given):
    """Whether ``given`` is the console's token (always, when it has none); constant time."""
    if not expected:
        return True
    if not given:
        return False
    return hmac.compare_digest(expected.encode(), given.encode())


def host_ok(host_header, bound_host, port):
    """Whether a request's Host header names the console (its bind address, or loopback by name)."""
    if not host_header:
        return False
    try:
        parts = urlsplit(f'//{host_header}')
        name, given_port = parts.hostname, parts.port
    except ValueError:
        return False
    if not name or (given_port is not None and given_port != port):
        return False
    if is_loopback(bound_host):
        return is_loopback(name)
    return True   # a token guards a console on a network address; its names are the network's


def origin_ok(origin, host_header, scheme='http'):
    """Whether a websocket's Origin is the console's own page (served over ``scheme``); no Origin: not a
    browser page, allowed."""
    if not origin:
        return True
    parts = urlsplit(origin)
    return parts.scheme == scheme and parts.netloc.lower() == (host_header or '').lower()


def refusal(path, headers, token, bound_host, port, websocket=False, scheme='http'):
    """Why a request is refused (a short reason), or None when it may proceed.

    ``headers``: a mapping with ``get`` (Host, Origin, Cookie, Authorization); ``scheme``: the page's,
    http or https.
    """
    host = headers.get('Host')
    if not host_ok(host, bound_host, port):
        return f'Host {host!r} is not this console'
    if websocket and not origin_ok(headers.get('Origin'), host, scheme):
        return f'Origin {headers.get("Origin")!r} is not this console\'s page'
    if not token_ok(token, request_token(path, headers.get('Cookie'), headers.get('Authorization'))):
        return 'wrong or missing token'
    return None


def cookie_header(token, secure=False):
    """The Set-Cookie value that lets the page's own requests carry ``token`` (over HTTPS only when
    ``secure``)."""
    return f'{COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict' + ('; Secure' if secure else '')

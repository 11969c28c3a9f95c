"""Who may open the console: the token, the Host and Origin checks, and the bind address (no rclpy).

On the loopback interface (the default, ``127.0.0.1``) only programs of
this machine reach the page, and a token is optional. Any other address
needs a token, and then every request without it, HTTP or websocket, is
refused (403). The token comes as ``?token=...`` in the URL (the address
the console prints), or as the cookie the page's first answer sets, so
the page's scripts and its websocket carry it without the URL.

Two checks hold with or without a token, against another web page in the
operator's browser: a request's ``Host`` must name the console itself
(DNS rebinding gives another name), and a websocket's ``Origin``, when a
browser sends one, must be the console's own page (another page may not
press its buttons).
"""

import hmac
import ipaddress
from urllib.parse import parse_qs, urlsplit

COOKIE = 'catheter_console_token'
MIN_TOKEN_LENGTH = 8
LOOPBACK_NAMES = ('localhost', 'localhost.localdomain', 'ip6-localhost')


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


def check_configuration(host, token):
    """Raise AccessError unless ``host`` and ``token`` may serve: a non-loopback host needs a token."""
    if not host:
        raise AccessError("parameter 'host': empty (127.0.0.1 serves this machine only)")
    if token and len(token) < MIN_TOKEN_LENGTH:
        raise AccessError(f"parameter 'token': at least {MIN_TOKEN_LENGTH} characters")
    if token and any(c.isspace() or c in ';,"' for c in token):
        raise AccessError("parameter 'token': no spaces, ';', ',' or '\"'")
    if not is_loopback(host) and not token:
        raise AccessError(f"parameter 'token': host {host!r} is not a loopback address, so the console "
                          'needs a token (--token), or every machine that reaches it could steer')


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


def origin_ok(origin, host_header):
    """Whether a websocket's Origin is the console's own page; no Origin: not a browser page, allowed."""
    if not origin:
        return True
    parts = urlsplit(origin)
    return parts.scheme in ('http', 'https') and parts.netloc.lower() == (host_header or '').lower()


def refusal(path, headers, token, bound_host, port, websocket=False):
    """Why a request is refused (a short reason), or None when it may proceed.

    ``headers``: a mapping with ``get`` (Host, Origin, Cookie, Authorization).
    """
    host = headers.get('Host')
    if not host_ok(host, bound_host, port):
        return f'Host {host!r} is not this console'
    if websocket and not origin_ok(headers.get('Origin'), host):
        return f'Origin {headers.get("Origin")!r} is not this console\'s page'
    if not token_ok(token, request_token(path, headers.get('Cookie'), headers.get('Authorization'))):
        return 'wrong or missing token'
    return None


def cookie_header(token):
    """The Set-Cookie value that lets the page's own requests carry ``token``."""
    return f'{COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict'

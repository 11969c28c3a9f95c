"""The console over HTTPS and wss, started as its entry point with a throwaway site CA (no browser).

A client that trusts the site's CA gets the page and the websocket's scene
and snapshots; one that trusts another CA is refused the handshake, and so
are plain HTTP and TLS 1.2 on the TLS port. Each bad TLS or token setting
stops the console at start with exit code 2 and one line naming the
parameter, and the token is never in its output. The certificates are made
at test time (``catheter_link.certs.make_site``), one site per module.
"""

import datetime
import http.client
import json
import shutil
import ssl
import urllib.error
import urllib.request

import pytest

from catheter_bringup.graph import console_url
from catheter_link.certs import make_site

pytestmark = pytest.mark.processes

TOKEN = 'tls-test-token-0123'
AT_ONCE = 4   # consoles started together (2 cores: each takes a few seconds to import and refuse)
HOSTS = {'console': ['127.0.0.1', 'localhost'], 'operator': ['10.0.0.3']}


class Site:
    """The module's certificates: a site (the console's and another host's), a stranger site, an expired one."""

    def __init__(self, directory):
        self.directory = directory
        site = make_site(directory / 'site', HOSTS)
        self.ca = site.ca_certificate
        self.certificate, self.key = site.hosts['console'].certificate, site.hosts['console'].key
        self.other_key = site.hosts['operator'].key
        self.stranger_ca = make_site(directory / 'stranger', {'console': HOSTS['console']}).ca_certificate
        long_ago = datetime.datetime.now(datetime.timezone.utc) - datetime.timedelta(days=10)
        expired = make_site(directory / 'expired', {'console': HOSTS['console']}, days=1, now=long_ago)
        self.expired = expired.hosts['console']
        self.token_file = directory / 'token'
        self.token_file.write_text(TOKEN + '\n')
        self.token_file.chmod(0o600)

    def tls(self, **changes):
        """The console's TLS parameters, with ``changes``."""
        return {'tls_certificate': str(self.certificate), 'tls_key': str(self.key), 'tls_ca': str(self.ca),
                **changes}

    def copy(self, path, mode):
        """A copy of ``path`` with ``mode``."""
        copied = self.directory / f'{path.name}.{mode:o}'
        shutil.copyfile(path, copied)
        copied.chmod(mode)
        return copied


@pytest.fixture(scope='module')
def site(tmp_path_factory):
    return Site(tmp_path_factory.mktemp('console_tls'))


def _trusting(ca):
    context = ssl.create_default_context(cafile=str(ca))   # the site's CA alone: no system roots
    context.minimum_version = ssl.TLSVersion.TLSv1_3
    return context


def _get(url, context):
    opener = urllib.request.build_opener(urllib.request.ProxyHandler({}), urllib.request.HTTPSHandler(context=context))
    try:
        with opener.open(url, timeout=10) as answer:
            return answer.status, answer.read(), answer.headers
    except urllib.error.HTTPError as error:
        return error.code, error.read(), error.headers


def test_https_and_wss_for_a_client_that_trusts_the_site_ca_and_no_other(graph, site):
    from websockets.sync.client import connect
    console = graph.start('catheter_console', args=['--port', '0', '--token-file', str(site.token_file)],
                          params=site.tls())
    url = console_url(graph, console, timeout=60.0)
    assert url.startswith('https://127.0.0.1:') and TOKEN not in console.output()
    trusted = _trusting(site.ca)

    status, body, headers = _get(f'{url}?token={TOKEN}', trusted)
    assert status == 200 and b'id="estop"' in body
    assert 'Secure' in headers['Set-Cookie'].split(';')[-1]   # over HTTPS only
    assert _get(url, trusted)[0] == 403   # TLS is no token
    with connect(f'{url.replace("https", "wss")}ws?token={TOKEN}', ssl=trusted, proxy=None, open_timeout=10) as ws:
        assert json.loads(ws.recv(timeout=10))['type'] == 'scene'
        types = [json.loads(ws.recv(timeout=10))['type'] for _ in range(3)]
        assert 'state' in types, types

    # a client that trusts another CA, even one with a certificate of the same names, is refused
    stranger = _trusting(site.stranger_ca)
    with pytest.raises(urllib.error.URLError) as refused:
        _get(f'{url}?token={TOKEN}', stranger)
    assert isinstance(refused.value.reason, ssl.SSLCertVerificationError), refused.value
    with pytest.raises(ssl.SSLCertVerificationError):
        connect(f'{url.replace("https", "wss")}ws?token={TOKEN}', ssl=stranger, proxy=None, open_timeout=10)
    # TLS 1.2 is below the console's minimum
    old = _trusting(site.ca)
    old.minimum_version = old.maximum_version = ssl.TLSVersion.TLSv1_2
    with pytest.raises(urllib.error.URLError) as refused:
        _get(url, old)
    assert isinstance(refused.value.reason, ssl.SSLError), refused.value
    # plain HTTP to the TLS port gets no HTTP answer at all
    port = int(url.rsplit(':', 1)[1].strip('/'))
    plain = http.client.HTTPConnection('127.0.0.1', port, timeout=10)
    with pytest.raises((OSError, http.client.HTTPException)):
        plain.request('GET', f'/?token={TOKEN}', headers={'Host': f'127.0.0.1:{port}'})
        plain.getresponse()
    plain.close()
    assert console.alive(), console.output()


def bad_settings(site):
    """(id, parameters, arguments, the parameter the refusal names) of every setting the console refuses."""
    token = ['--token-file', str(site.token_file)]
    return [
        ('certificate missing', site.tls(tls_certificate=str(site.directory / 'none.crt')), token,
         'tls_certificate'),
        ('key readable by the group', site.tls(tls_key=str(site.copy(site.key, 0o640))), token, 'tls_key'),
        ('key readable by others', site.tls(tls_key=str(site.copy(site.key, 0o604))), token, 'tls_key'),
        ('certificate expired', site.tls(tls_certificate=str(site.expired.certificate),
                                         tls_key=str(site.expired.key), tls_ca=str(site.expired.ca)), token,
         'tls_certificate'),
        ('not signed by tls_ca', site.tls(tls_ca=str(site.stranger_ca)), token, 'tls_certificate'),
        ("another certificate's key", site.tls(tls_key=str(site.other_key)), token, 'tls_key'),
        ('no CA', {**site.tls(), 'tls_ca': ''}, token, 'tls_ca'),
        ('a CA that is a host certificate', site.tls(tls_ca=str(site.certificate)), token, 'tls_ca'),
        ('off loopback without TLS', {'host': '0.0.0.0'}, token, 'tls_certificate'),
        ('off loopback without a token', {**site.tls(), 'host': '0.0.0.0'}, [], 'token'),
        ('token file readable by others', {}, ['--token-file', str(site.copy(site.token_file, 0o644))],
         'token_file'),
        ('the token as a parameter', {'token': TOKEN}, [], 'token'),
        ('a token twice', {'token_file': str(site.token_file)}, ['--token', TOKEN], 'token_file'),
    ]


def test_each_bad_tls_or_token_setting_exits_2_naming_its_parameter_and_never_the_token(graph, site):
    cases = bad_settings(site)
    for first in range(0, len(cases), AT_ONCE):
        started = [(case, graph.start('catheter_console', args=['--port', '0', *case[2]], params=case[1],
                                      name=f'console-{first + i}', expect_exit=True))
                   for i, case in enumerate(cases[first:first + AT_ONCE])]
        for (what, _, _, named), process in started:
            assert process.wait(timeout=60.0) == 2, (what, process.output())
            lines = [line for line in process.output().splitlines() if 'configuration error' in line]
            assert len(lines) == 1 and f"parameter '{named}'" in lines[0], (what, process.output())
            # a command line may carry the token (the test's own --token), the output never
            assert TOKEN not in process.output(), (what, process.output())

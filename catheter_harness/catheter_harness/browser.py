"""A headless Chromium driven over the DevTools protocol: open a page, read it, click, take pixels.

For the console's browser tests and its screenshot: Debian's ``chromium``
(``apt-get install chromium``), started as a fresh process with an empty
profile and no network of its own (the flags below: without the
background-networking ones, a closed network refuses its connections and it
stalls), WebGL on the SwiftShader software renderer (no GPU, no display).
It is driven with the DevTools protocol over a websocket (the ``websockets``
client), one request at a time; every wait is bounded.
"""

import base64
import itertools
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

from catheter_harness.waiting import wait_until

CHROMIUM = '/usr/bin/chromium'
FLAGS = ('--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--disable-default-apps', '--disable-extensions', '--mute-audio', '--hide-scrollbars',
         '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist',
         '--remote-debugging-address=127.0.0.1', '--remote-debugging-port=0')
START_TIMEOUT = 30.0   # s for the browser to offer its DevTools endpoint (a busy 2-core machine)


def chromium_path():
    """Debian's chromium, or another on PATH (CHROMIUM names one); None when there is none."""
    for candidate in (os.environ.get('CHROMIUM'), CHROMIUM, shutil.which('chromium'),
                      shutil.which('chromium-browser')):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return candidate
    return None


class BrowserError(AssertionError):
    """The browser did not do what was asked in time, or answered with an error."""


class Browser:
    """One headless Chromium process and its first page; a context manager."""

    def __init__(self, width=1400, height=1000, executable=None, flags=()):
        """``flags``: more of Chromium's, such as the one certificate it may trust beside the system's."""
        from websockets.sync.client import connect
        self.executable = executable or chromium_path()
        if self.executable is None:
            raise FileNotFoundError('no chromium (apt-get install chromium)')
        self.profile = tempfile.mkdtemp(prefix='catheter-chromium-')
        self.log = open(Path(self.profile) / 'chromium.log', 'wb')
        self.popen = subprocess.Popen(
            [self.executable, *FLAGS, *flags, f'--user-data-dir={self.profile}', f'--window-size={width},{height}',
             'about:blank'], stdout=self.log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            start_new_session=True)
        self._ids = itertools.count(1)
        self.events = []
        try:
            port = wait_until(self._devtools_port, START_TIMEOUT, 'chromium to offer DevTools',
                              between=self._check_alive, detail=self.output)
            page = wait_until(lambda: self._page_target(port), START_TIMEOUT, 'chromium\'s first page',
                              between=self._check_alive, detail=self.output)
            self._connection = connect(page, max_size=None, open_timeout=START_TIMEOUT, proxy=None)
            self.socket = self._connection.__enter__()
            self.call('Page.enable')
            self.call('Runtime.enable')
            self.call('Network.enable')
            self.call('Emulation.setDeviceMetricsOverride', width=width, height=height, deviceScaleFactor=1,
                      mobile=False)
        except BaseException:
            self.close()
            raise

    # -- process -----------------------------------------------------------------

    def output(self):
        try:
            return (Path(self.profile) / 'chromium.log').read_text(errors='replace')[-3000:]
        except OSError:
            return ''

    def _check_alive(self, seconds):
        if self.popen.poll() is not None:
            raise BrowserError(f'chromium exited with code {self.popen.returncode}\n{self.output()}')
        time.sleep(seconds)

    def _devtools_port(self):
        try:
            return int((Path(self.profile) / 'DevToolsActivePort').read_text().split()[0])
        except (OSError, ValueError, IndexError):
            return None

    @staticmethod
    def _page_target(port):
        opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
        try:
            with opener.open(f'http://127.0.0.1:{port}/json/list', timeout=5) as answer:
                targets = json.loads(answer.read())
        except OSError:
            return None
        pages = [t for t in targets if t.get('type') == 'page']
        return pages[0]['webSocketDebuggerUrl'] if pages else None

    def close(self):
        connection = getattr(self, '_connection', None)
        if connection is not None:
            connection.__exit__(None, None, None)
            self._connection = None
        if self.popen.poll() is None:
            try:
                os.killpg(self.popen.pid, signal.SIGTERM)
                self.popen.wait(timeout=5)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                try:
                    os.killpg(self.popen.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.popen.wait(timeout=5)
        self.log.close()
        shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- the protocol ----------------------------------------------------------------

    def call(self, method, timeout=20.0, **params):
        """One DevTools request; its result, or BrowserError with the protocol's error."""
        identity = next(self._ids)
        self.socket.send(json.dumps({'id': identity, 'method': method, 'params': params}))
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise BrowserError(f'{method}: no answer within {timeout} s')
            try:
                message = json.loads(self.socket.recv(timeout=remaining))
            except TimeoutError:
                continue
            if message.get('id') == identity:
                if 'error' in message:
                    raise BrowserError(f'{method}: {message["error"]}')
                return message.get('result', {})
            if 'method' in message:
                self.events.append(message)
                del self.events[:-200]   # only the recent ones

    def evaluate(self, expression, timeout=20.0):
        """The value of a JavaScript expression in the page (promises awaited)."""
        result = self.call('Runtime.evaluate', timeout=timeout, expression=expression, returnByValue=True,
                           awaitPromise=True)
        if 'exceptionDetails' in result:
            raise BrowserError(f'{expression!r}: {result["exceptionDetails"].get("text")} '
                               f'{result["exceptionDetails"].get("exception", {}).get("description", "")}')
        return result['result'].get('value')

    def open(self, url, timeout=20.0):
        """Navigate to ``url``; returns the HTTP status of the page."""
        self.events.clear()
        loader = self.call('Page.navigate', url=url).get('loaderId')

        def status():   # the answer to this navigation's document (a late event of the last one is not)
            for event in self.events:
                params = event.get('params', {})
                if (event.get('method') == 'Network.responseReceived' and params.get('type') == 'Document'
                        and params.get('loaderId') == loader):
                    return params['response']['status']
            return None
        wait_until(lambda: self.evaluate('document.readyState') == 'complete' and status() is not None, timeout,
                   f'{url} to load', between=time.sleep, detail=self.output)
        return status()

    def wait_for(self, expression, timeout=10.0, what=None):
        """Poll a JavaScript expression until it is truthy; its value."""
        return wait_until(lambda: self.evaluate(expression), timeout, what or expression,
                          between=time.sleep)

    def rect(self, element_id):
        """(x, y, width, height) of an element in CSS px of the viewport."""
        box = self.evaluate(f'(() => {{ const r = document.getElementById({json.dumps(element_id)})'
                            '.getBoundingClientRect(); return [r.x, r.y, r.width, r.height]; })()')
        return tuple(box)

    def click(self, element_id):
        """A real mouse click (press and release) at the middle of an element."""
        x, y, width, height = self.rect(element_id)
        cx, cy = x + width / 2, y + height / 2
        for kind in ('mousePressed', 'mouseReleased'):
            self.call('Input.dispatchMouseEvent', type=kind, x=cx, y=cy, button='left', clickCount=1)

    def screenshot(self, element_id=None):
        """PNG bytes of the viewport, or of one element's box."""
        params = {'format': 'png'}
        if element_id is not None:
            x, y, width, height = self.rect(element_id)
            params['clip'] = {'x': x, 'y': y, 'width': width, 'height': height, 'scale': 1}
        else:
            params['captureBeyondViewport'] = False
        return base64.b64decode(self.call('Page.captureScreenshot', **params)['data'])

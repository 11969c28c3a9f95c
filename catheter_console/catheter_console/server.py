"""The console's web server: the page's files over HTTP(S) and the live data over a websocket (no rclpy).

One asyncio loop in a thread of its own (the node's executor keeps the
main thread), on the ``websockets`` library: its ``process_request`` hook
sees every request first, so the access checks (:mod:`catheter_console.access`)
hold for the page, its scripts and the websocket alike, and a request for
anything but ``/ws`` is answered with a file from a fixed table (no path
is ever joined from a request). The node calls :meth:`ConsoleServer.publish`
from its thread with each snapshot; each client gets the newest one (a
slow client skips snapshots rather than queueing them). What changes
seldom (the planning panel) goes out by :meth:`ConsoleServer.latch`: to
every client when it changes, and to each new client after the scene. What a client sends
is handed to ``on_message(text)`` in the server's thread: the node queues it
and wakes its executor. Given an ``ssl.SSLContext`` it serves HTTPS and wss
on the same port (the page opens ``wss:`` when it was loaded over ``https:``).
"""

import asyncio
import json
import mimetypes
import threading
from pathlib import Path

from websockets.asyncio.server import broadcast, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Response

from catheter_console.access import cookie_header, refusal, request_token, token_ok

WEB = Path(__file__).resolve().parent / 'web'
WEBSOCKET_PATH = '/ws'
START_TIMEOUT = 10.0       # s for the server to bind
WRITE_LIMIT = 256 * 1024   # bytes buffered for a client before broadcast skips it
MAX_CLIENT_MESSAGE = 4096  # bytes: a client's message is one control


def static_files(three_dir):
    """URL path -> file of every file the console serves: the page, and three.js from ``three_dir``."""
    files = {'/': WEB / 'index.html', '/index.html': WEB / 'index.html',
             '/console.js': WEB / 'console.js', '/console.css': WEB / 'console.css'}
    if three_dir is not None:
        three = Path(three_dir)
        for relative in ('build/three.module.js', 'build/three.core.js',
                         'examples/jsm/controls/OrbitControls.js'):
            files[f'/three/{relative}'] = three / relative
    return files


def _response(status, reason, body, content_type='text/plain; charset=utf-8', extra=()):
    headers = Headers([('Content-Type', content_type), ('Content-Length', str(len(body))),
                       ('Cache-Control', 'no-store'), ('X-Content-Type-Options', 'nosniff'),
                       ('Connection', 'close'), *extra])
    return Response(status, reason, headers, body)


class ConsoleServer:
    """Serves the page and the websocket on ``host``:``port`` (0: any free port) from a thread.

    ``scene``: the JSON-ready message each client gets first (the vessel map,
    the views, the key map); ``on_message(text)``: called for each message a
    client sends; ``on_refused(reason)``: for each refused request;
    ``ssl_context``: an ``ssl.SSLContext`` to serve HTTPS and wss with (None: HTTP and ws).
    """

    def __init__(self, host, port, token, scene, three_dir, on_message, on_refused=None, ssl_context=None):
        self.host, self.requested_port, self.token = host, port, token
        self.ssl_context = ssl_context
        self.scheme = 'http' if ssl_context is None else 'https'
        self.scene_text = json.dumps(scene)
        self.latched = {}   # message type -> its newest text (the server's thread reads it)
        self.files = static_files(three_dir)
        self.on_message = on_message
        self.on_refused = on_refused or (lambda reason: None)
        self.port = None
        self.loop = None
        self.clients = set()
        self.sent = 0
        self.refused = 0
        self._server = None
        self._started = threading.Event()
        self._error = None
        self._thread = threading.Thread(target=self._run, name='catheter_console_server', daemon=True)

    # -- from the node's thread ----------------------------------------------------

    def start(self):
        """Bind and serve; raises OSError (port taken, bad address) in the caller's thread."""
        self._thread.start()
        if not self._started.wait(START_TIMEOUT):
            raise OSError(f'the console server did not start within {START_TIMEOUT} s')
        if self._error is not None:
            raise self._error
        return self.port

    def url(self):
        """The page's address, without the token (a credential: the operator adds ``?token=`` once)."""
        host = f'[{self.host}]' if ':' in self.host else self.host
        return f'{self.scheme}://{host}:{self.port}/'

    def publish(self, snapshot):
        """Send ``snapshot`` (JSON-ready) to every client; returns at once."""
        if self.loop is None or not self.clients:
            return
        text = json.dumps(snapshot, separators=(',', ':'))
        self.loop.call_soon_threadsafe(self._broadcast, text)

    def latch(self, message):
        """Send ``message`` (JSON-ready, with a ``type``) to every client, and to each that connects later
        (after the scene) until a message of its type replaces it; returns at once."""
        text = json.dumps(message, separators=(',', ':'))
        if self.loop is None:
            self.latched[message['type']] = text
        else:
            self.loop.call_soon_threadsafe(self._latch, message['type'], text)

    def stop(self, timeout=2.0):
        if self.loop is not None and self._server is not None:
            self.loop.call_soon_threadsafe(self._server.close)
        self._thread.join(timeout)

    # -- the server's thread -------------------------------------------------------

    def _run(self):
        try:
            asyncio.run(self._serve())
        except Exception as exc:  # noqa: BLE001 (reported to start(), never raised in the thread)
            self._error = self._error or exc
            self._started.set()

    async def _serve(self):
        self.loop = asyncio.get_running_loop()
        try:
            self._server = await serve(self._handler, self.host, self.requested_port,
                                       process_request=self._process_request, ssl=self.ssl_context,
                                       max_size=MAX_CLIENT_MESSAGE, write_limit=WRITE_LIMIT,
                                       compression=None, server_header=None)
        except OSError as exc:
            self._error = exc
            self._started.set()
            return
        self.port = self._server.sockets[0].getsockname()[1]
        self._started.set()
        await self._server.wait_closed()

    def _refuse(self, status, reason, text):
        self.refused += 1
        self.on_refused(reason)
        return _response(status, reason, text.encode())

    def _process_request(self, connection, request):
        path = request.path
        plain = path.split('?', 1)[0]
        websocket = plain == WEBSOCKET_PATH
        reason = refusal(path, request.headers, self.token, self.host, self.port, websocket=websocket,
                         scheme=self.scheme)
        if reason is not None:
            return self._refuse(403, 'Forbidden', f'catheter_console: refused: {reason}\n')
        if websocket:
            return None   # the handshake goes on
        file = self.files.get(plain)
        if file is None:
            return _response(404, 'Not Found', b'not found\n')
        try:
            body = file.read_bytes()
        except OSError:
            return _response(404, 'Not Found', f'{plain}: not installed (see catheter_console/README.md)\n'.encode())
        content_type = mimetypes.guess_type(file.name)[0] or 'application/octet-stream'
        if file.suffix == '.js':
            content_type = 'text/javascript'
        extra = ()
        if self.token and token_ok(self.token, request_token(path)):   # constant time, as every check
            # the page's own requests carry it; over HTTPS only when served so
            extra = (('Set-Cookie', cookie_header(self.token, secure=self.ssl_context is not None)),)
        return _response(200, 'OK', body, f'{content_type}; charset=utf-8', extra)

    async def _handler(self, connection):
        self.clients.add(connection)
        try:
            await connection.send(self.scene_text)
            for text in list(self.latched.values()):
                await connection.send(text)
            async for message in connection:
                self.on_message(message)
        except ConnectionClosed:
            pass
        finally:
            self.clients.discard(connection)

    def _latch(self, kind, text):
        self.latched[kind] = text
        broadcast(self.clients, text)

    def _broadcast(self, text):
        broadcast(self.clients, text)
        self.sent += 1

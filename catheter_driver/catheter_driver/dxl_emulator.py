"""`dxl_emulator`, the servo emulator as a program: a pseudo-terminal, a control socket, main().

The driver opens the pty's slave side (or the stable symlink ``--link``)
exactly as it opens a U2D2's /dev/ttyUSB0; this module moves bytes between
the pty master and :class:`catheter_driver.emulator.EmulatedServos`. The line
speed the driver set is read back from the pty (master and slave share one
termios), so a servo at another Baud Rate(8) hears nothing, as on a real bus.

Control channel: a Unix stream socket taking one text command per line and
answering one JSON line (commands in :data:`COMMANDS`: the usage of each
beside what carries it out, so ``--help`` and every error quote the one table)::

    echo 'no_reply 2 on' | socat - UNIX-CONNECT:/tmp/dxl.sock
    dxl_emulator --send /tmp/dxl.sock 'hw_error 3 overload'
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import select
import signal
import socket
import sys
import termios
import threading
import time
import tty
from typing import Callable, NamedTuple, Optional

from catheter_driver import control_table as ct
from catheter_driver.emulator import EmulatedServos
from catheter_driver.protocol import Framer

_SPEEDS = {getattr(termios, f'B{bps}'): bps for bps in ct.BAUD_RATES.values()
           if hasattr(termios, f'B{bps}')}

#: A reply delayed at least this long (s) is the slow-servo fault, not a Return Delay
#: Time (at most 508 us): what the master sends meanwhile is not heard.
_BUSY_DELAY = 0.005
#: s the serving loop waits for input before it looks again, and the lateness beyond it
#: that counts as this process not running (excused from the Bus Watchdog, see _serve).
_POLL = 0.02
_STALL_SLACK = 0.02


class EmulatorError(ValueError):
    """A control command that cannot be carried out."""


class Arguments:
    """The words after a control command's name, read with the command's usage at hand."""

    def __init__(self, name: str, usage: str, words: list[str]):
        self.name, self.usage, self.words = name, usage, words

    def misused(self, detail: str = '') -> EmulatorError:
        return EmulatorError(f'{self.name}: {detail}usage: {self.usage}')

    def servo_id(self) -> int:
        """The first word, a servo ID."""
        if not self.words:
            raise self.misused('needs a servo ID; ')
        try:
            return int(self.words[0])
        except ValueError:
            raise EmulatorError(f'{self.name}: servo ID must be an integer, '
                                f'got {self.words[0]!r}') from None

    def switch(self, index: int = 1) -> bool:
        """The word at ``index``, on or off."""
        if len(self.words) <= index or self.words[index] not in ('on', 'off'):
            raise self.misused()
        return self.words[index] == 'on'


def _hardware_error(emulator: 'PtyEmulator', args: Arguments) -> None:
    dxl_id = args.servo_id()
    try:
        bits = ct.HardwareError[args.words[1].upper()]
    except (IndexError, KeyError):
        raise args.misused() from None
    emulator.servos.raise_hardware_error(dxl_id, bits)


def _stall(emulator: 'PtyEmulator', args: Arguments) -> None:
    dxl_id, enabled = args.servo_id(), args.switch()
    overload_after = float(args.words[2]) if len(args.words) > 2 else None
    emulator.servos.set_stalled(dxl_id, enabled, overload_after)


def _slow(emulator: 'PtyEmulator', args: Arguments) -> None:
    dxl_id = args.servo_id()
    if len(args.words) < 2:
        raise args.misused()
    emulator.servos.set_slow(dxl_id, float(args.words[1]))


class Command(NamedTuple):
    """A control command: its usage line (``--help``, errors), and what carries it out
    (returns the answer's fields beyond ``ok``, or None)."""

    usage: str
    run: Callable[['PtyEmulator', Arguments], Optional[dict]]


COMMANDS: dict[str, Command] = {
    'no_reply': Command('no_reply ID on|off   the servo answers nothing',
                        lambda emulator, args: emulator.servos.set_no_reply(args.servo_id(),
                                                                         args.switch())),
    'crc': Command('crc ID on|off        status packets with a corrupted CRC',
                   lambda emulator, args: emulator.servos.set_corrupt_crc(args.servo_id(),
                                                                       args.switch())),
    'hw_error': Command('hw_error ID overload|overheating|input_voltage|electrical_shock|'
                        'motor_encoder', _hardware_error),
    'stall': Command('stall ID on|off [OVERLOAD_AFTER_S]   the shaft cannot follow its goal',
                     _stall),
    'slow': Command('slow ID SECONDS      extra delay before every reply', _slow),
    'power_cycle': Command('power_cycle ID       RAM reset, multi-turn count lost',
                           lambda emulator, args: emulator.servos.power_cycle(args.servo_id())),
    'unplug': Command('unplug               the port vanishes (pty closed, link removed)',
                      lambda emulator, args: emulator.unplug()),
    'replug': Command('replug               the port comes back (new pty, same link)',
                      lambda emulator, args: emulator.replug()),
    'clear': Command('clear                remove every injected servo fault',
                     lambda emulator, args: emulator.servos.clear_faults()),
    'snapshot': Command('snapshot             state of every servo',
                        lambda emulator, args: {'servos': {str(k): v for k, v in
                                                           emulator.servos.snapshot().items()}}),
    'stats': Command('stats                bytes and packets seen on the wire',
                     lambda emulator, args: emulator.servos.stats()),
    'record': Command('record on|off        record every applied Goal Position write and the '
                      'times of the feedback reads (for tests and benchmarks)',
                      lambda emulator, args: emulator.servos.record_goals(args.switch(0))),
    'goals': Command('goals                the goal writes recorded since the last goals (then '
                     'forgotten)', lambda emulator, args: {'goals': emulator.servos.take_goal_log()}),
    'reads': Command('reads                the feedback read times recorded since the last reads '
                     '(then forgotten)',
                     lambda emulator, args: {'reads': emulator.servos.take_feedback_reads()}),
    'events': Command('events               hardware errors latched and torque writes since the '
                      'last events', lambda emulator, args: {'events': emulator.servos.take_events()}),
}


def apply_command(emulator: 'PtyEmulator', line: str) -> dict:
    """Carry out one control command; returns the JSON-able answer."""
    words = line.split()
    if not words:
        raise EmulatorError('empty command')
    name = words[0]
    command = COMMANDS.get(name)
    if command is None:
        raise EmulatorError(f'unknown command {name!r}; commands: {", ".join(COMMANDS)}')
    try:
        answer = command.run(emulator, Arguments(name, command.usage, words[1:]))
    except KeyError as error:   # a servo ID the emulator does not have
        raise EmulatorError(str(error.args[0])) from None
    return {'ok': True, **(answer or {})}


class PtyEmulator:
    """Serves :class:`EmulatedServos` on a pseudo-terminal from a thread.

    Parameters
    ----------
    servos : EmulatedServos
    link : str, optional
        A symlink kept pointing at the current pty slave, so the port keeps
        its name across ``unplug``/``replug``.
    control : str, optional
        Path of the control socket.
    wire_time : bool
        Also wait the time the bytes would take on a real wire at the line
        speed (10 bits per byte), for benchmarks.
    """

    def __init__(self, servos: EmulatedServos, link: Optional[str] = None,
                 control: Optional[str] = None, wire_time: bool = False):
        self.servos = servos
        self.link = link
        self.control_path = control
        self.wire_time = wire_time
        self._master: Optional[int] = None
        self._slave: Optional[int] = None
        self.slave_path: Optional[str] = None
        self._framer = Framer()
        self._lock = threading.Lock()
        self._stop_r, self._stop_w = os.pipe()
        self._thread: Optional[threading.Thread] = None
        self._control: Optional[socket.socket] = None
        self._clients: list[socket.socket] = []
        self._client_buffers: dict[socket.socket, bytes] = {}
        self._awake = time.monotonic()   # when the serving loop last ran (see _wake)

    @property
    def port(self) -> str:
        """The path a driver should open."""
        return self.link or self.slave_path

    def start(self) -> 'PtyEmulator':
        self._open_pty()
        if self.control_path:
            if os.path.exists(self.control_path):
                os.unlink(self.control_path)
            self._control = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            self._control.bind(self.control_path)
            self._control.listen(4)
        self._thread = threading.Thread(target=self._serve, name='dxl_emulator', daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        os.write(self._stop_w, b'x')
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._close_pty()
        for client in self._clients:
            client.close()
        if self._control is not None:
            self._control.close()
            if os.path.exists(self.control_path):
                os.unlink(self.control_path)
        os.close(self._stop_r)
        os.close(self._stop_w)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def unplug(self) -> None:
        """The port vanishes: an open driver gets I/O errors, a new open fails."""
        with self._lock:
            self._close_pty()

    def replug(self) -> None:
        with self._lock:
            if self._master is None:
                self._open_pty()

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)   # no echo or line editing before the driver sets the line
        self._master, self._slave = master, slave
        self.slave_path = os.ttyname(slave)
        self._framer = Framer()
        if self.link:
            temporary = self.link + '.new'
            if os.path.lexists(temporary):
                os.unlink(temporary)
            os.symlink(self.slave_path, temporary)
            os.replace(temporary, self.link)

    def _close_pty(self) -> None:
        if self.link and os.path.lexists(self.link):
            os.unlink(self.link)
        for fd in (self._master, self._slave):
            if fd is not None:
                os.close(fd)
        self._master = self._slave = None

    def _line_speed(self) -> Optional[int]:
        try:
            return _SPEEDS.get(termios.tcgetattr(self._master)[4])
        except termios.error:
            return None

    def _serve(self) -> None:
        self._awake = time.monotonic()
        while True:
            with self._lock:
                master = self._master
            readers = [self._stop_r] + ([master] if master is not None else [])
            readers += ([self._control] if self._control else []) + self._clients
            try:
                ready, _, _ = select.select(readers, [], [], _POLL)
            except OSError as exc:
                if exc.errno != errno.EBADF:
                    raise
                continue   # unplug(), called from another thread, closed the pty after we read it: look again
            if self._stop_r in ready:
                return
            self._wake()
            if master is not None and master in ready:
                self._serve_bus(master)
            if self._control is not None and self._control in ready:
                client, _ = self._control.accept()
                self._clients.append(client)
                self._client_buffers[client] = b''
            for client in [c for c in self._clients if c in ready]:
                self._serve_client(client)

    def _wake(self) -> None:
        """Longer than a poll since the last wake-up: this process was not running.

        What the master sent meanwhile waited in the pty: not bus silence.
        """
        now = time.monotonic()
        late = now - self._awake - _POLL
        if late > _STALL_SLACK:
            self.servos.excuse_silence(late)
        self._awake = now

    def _serve_bus(self, master: int) -> None:
        with self._lock:
            if master != self._master:
                return
            try:
                data = os.read(master, 4096)
            except OSError:
                return   # nobody has the slave open any more
            self._wake()
            baud = self._line_speed()
            late = False
            for packet in self._framer.feed(data):
                for reply in self.servos.handle(packet, baud):
                    delay = reply.delay
                    late |= reply.delay >= _BUSY_DELAY
                    if self.wire_time and baud:
                        delay += len(reply.data) * 10.0 / baud
                    if delay > 0:
                        time.sleep(delay)
                    try:
                        os.write(master, reply.data)
                    except OSError:
                        return
            if late:
                self._drop_pending(master)

    def _drop_pending(self, master: int) -> None:
        """A servo busy with a late reply (the slow fault) heard nothing meanwhile.

        What the master sent during the delay (its retries) is dropped, as on a
        half-duplex bus, instead of queueing up: a backlog would never drain
        while the master keeps polling, and would starve the control channel.
        """
        try:
            while select.select([master], [], [], 0.0)[0]:
                if not os.read(master, 4096):
                    break
        except OSError:
            pass
        self._framer = Framer()

    def _serve_client(self, client: socket.socket) -> None:
        try:
            chunk = client.recv(4096)
        except OSError:
            chunk = b''
        if not chunk:
            self._clients.remove(client)
            self._client_buffers.pop(client, None)
            client.close()
            return
        buffer = self._client_buffers[client] + chunk
        *lines, rest = buffer.split(b'\n')
        self._client_buffers[client] = rest
        for line in lines:
            try:
                answer = apply_command(self, line.decode('utf-8', 'replace'))
            except (EmulatorError, ValueError) as error:
                answer = {'ok': False, 'error': str(error)}
            client.sendall(json.dumps(answer).encode() + b'\n')


def send_command(control_path: str, command: str, timeout: float = 5.0) -> dict:
    """Send one command to a running emulator's control socket; returns its answer."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as client:
        client.settimeout(timeout)
        client.connect(control_path)
        client.sendall(command.encode() + b'\n')
        answer = b''
        while not answer.endswith(b'\n'):
            chunk = client.recv(65536)
            if not chunk:
                break
            answer += chunk
    return json.loads(answer)


def _log(line: str) -> None:
    print(f'dxl_emulator: {line}', file=sys.stderr, flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog='dxl_emulator',
        description='Emulated XL330-M288-T servos on a pseudo-terminal (Dynamixel Protocol 2.0).',
        epilog='control commands:\n  ' + '\n  '.join(c.usage for c in COMMANDS.values()),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--ids', type=int, nargs='+', default=[1, 2, 3, 4], help='servo IDs')
    parser.add_argument('--baud', type=int, default=1_000_000,
                        help='Baud Rate(8) of every servo, bit/s (default 1000000)')
    parser.add_argument('--firmware', type=int, default=52, help='Firmware Version(6)')
    parser.add_argument('--model', type=int, default=ct.XL330_M288_MODEL_NUMBER,
                        help='Model Number(0) (1200 = XL330-M288)')
    parser.add_argument('--positions', type=int, nargs='+', help='initial shaft ticks per servo')
    parser.add_argument('--link', default='/tmp/ttyDXL',
                        help='stable symlink to the pty (default /tmp/ttyDXL)')
    parser.add_argument('--control', help='control socket path (default: LINK.sock)')
    parser.add_argument('--fault', action='append', default=[], metavar='COMMAND',
                        help="a control command applied at start, e.g. --fault 'no_reply 2 on'")
    parser.add_argument('--wire-time', action='store_true',
                        help='also wait the wire time of every reply at the line speed')
    parser.add_argument('--send', nargs=2, metavar=('SOCKET', 'COMMAND'),
                        help='send COMMAND to a running emulator and print its answer')
    args = parser.parse_args(argv)
    if args.send:
        print(json.dumps(send_command(*args.send)))
        return 0
    if args.positions and len(args.positions) != len(args.ids):
        parser.error(f'--positions has {len(args.positions)} values for {len(args.ids)} --ids')
    try:
        servos = EmulatedServos(args.ids, firmware=args.firmware, model=args.model,
                                baud=args.baud, positions=args.positions)
    except ValueError as error:
        parser.error(str(error))
    for servo in servos.servos:
        servo.on_event = _log
    emulator = PtyEmulator(servos, link=args.link, control=args.control or args.link + '.sock',
                           wire_time=args.wire_time)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    emulator.start()
    for command in args.fault:
        try:
            apply_command(emulator, command)
        except EmulatorError as error:
            emulator.stop()
            parser.error(f'--fault {command!r}: {error}')
    print(f'dxl_emulator: {len(args.ids)} XL330 (IDs {args.ids}) at {args.baud} bit/s on '
          f'{emulator.slave_path}, link {emulator.port}, control {emulator.control_path}',
          flush=True)
    stop.wait()
    emulator.stop()
    return 0


if __name__ == '__main__':
    sys.exit(main())

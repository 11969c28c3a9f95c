"""What every graph catheter_bringup starts shares: its processes, its domain, its run and its stop.

``catheter_demo`` (the simulator or the servo emulator) and ``catheter_handle``
(a real handle) each describe their graph as a list of :class:`Process`
and hand it to :func:`run_graph`, which starts one process per entry point
(catheter_harness's ProcessGroup, every log in the output folder), says
where the console serves, runs the caller's watch, and always stops every
process: at the watch's end, on a failure (a process died, a wait timed
out), on Ctrl-C and on SIGTERM alike. :func:`hold_graph_domain` keeps the
graph's ROS domain for the run, so that a test, a demo and a handle on one
machine never meet.
"""

import enum
import math
import os
import re
import signal
import subprocess
import sys
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from catheter_harness.domains import hold_domain, hold_this_domain
from catheter_harness.processes import READY_TIMEOUT, ProcessGroup
from catheter_msgs.msg import CatheterState

DEFAULT_DOMAIN = 42
BAG_DIR = 'session_bag'        # in the output directory
LOG_DIR = 'logs'
CONSOLE = 'catheter_console'
CONSOLE_PORT = 8080
CONSOLE_URL = re.compile(r'console at (\S+)')   # the line catheter_console logs once it serves
CONSOLE_TOKEN_WORDS = re.compile(r'console at \S+ \((.*)\)')   # and, after the URL, where its token is
CONSOLE_START_TIMEOUT = 30.0                    # s for the console to serve (a busy 2-core machine)
RECORDER_READY = 'recording ['   # bag_record's line once it has subscribed every topic


@dataclass
class Process:
    """One process of a graph, as :meth:`ProcessGroup.start` takes it."""

    executable: str
    params: dict = field(default_factory=dict)    # the node's own, on top of ros_args' files
    args: list = field(default_factory=list)      # before --ros-args
    ros_args: list = field(default_factory=list)  # after --ros-args
    stdin: object = subprocess.DEVNULL
    ready: tuple = ()   # files that exist once the process is ready for the next one
    ready_line: str = ''   # or the words its log has once it is


def recorder_process(output):
    """bag_record, every topic of the contract into ``output/BAG_DIR``; the next process starts
    once it has subscribed them, so that the bag holds the session from its start."""
    return Process('bag_record', args=['-o', str(Path(output) / BAG_DIR)], ready_line=RECORDER_READY)


def teleop_process(input_name, device):
    """The person's input: joystick_node on ``device`` (``gamepad``) or keyboard_node
    (``keyboard``, on this terminal, which the status line shares); insertion enabled."""
    if input_name == 'gamepad':
        return Process('joystick_node', params={'device': device, 'insertion_enabled': True})
    return Process('keyboard_node', params={'insertion_enabled': True}, stdin=sys.stdin)


def console_process(port, params=None, token_file=None):
    """The operator's page: it acts on a click only, never by itself. ``params``: its own (the scene's);
    ``token_file``: the file of its token (the token itself never goes on a command line, nor into the
    parameter file the output folder keeps)."""
    params = dict(params or {})
    if token_file is not None:
        params['token_file'] = str(Path(token_file).resolve())
    return Process(CONSOLE, args=['--port', str(port)], params=params)


def start_processes(graph, processes):
    """Start each process, waiting (bounded) for the files or the log line of one that says when
    it is ready."""
    for process in processes:
        started = graph.start(process.executable, name=process.executable, params=process.params,
                              args=process.args, ros_args=process.ros_args, stdin=process.stdin,
                              ready=process.ready)
        if process.ready_line:
            graph.wait_until(lambda: process.ready_line in started.output(), READY_TIMEOUT,
                             f'{started.name} to log {process.ready_line!r}')


def console_url(graph, console, timeout=CONSOLE_START_TIMEOUT):
    """The URL the ``console`` process of ``graph`` serves on, from its log (bounded wait; a
    console that died fails it)."""
    return graph.wait_until(lambda: (CONSOLE_URL.search(console.output()) or [None, None])[1], timeout,
                            f'{CONSOLE} to serve')


class DomainHeld(Exception):
    """The ROS domain asked for is another graph's on this machine."""


def hold_graph_domain(requested):
    """The graph's ROS domain and its lock (keep it open for the whole run): ``requested``
    itself, or DomainHeld when another graph holds it; without a request (None), DEFAULT_DOMAIN
    or, when that one is held, the next free one."""
    if requested is None:
        return hold_domain(DEFAULT_DOMAIN)
    lock = hold_this_domain(requested)
    if lock is None:
        raise DomainHeld(f'ROS domain {requested} is held by another graph on this machine (a test, '
                         'a demo or a handle): choose another --domain-id, or leave it out for a free one')
    return requested, lock


def add_graph_arguments(parser, output_root):
    """The options every graph has: the console, the ROS domain, the output folder."""
    parser.add_argument('--no-console', dest='console', action='store_false',
                        help="leave out catheter_console, the operator's console in the browser")
    parser.add_argument('--console-port', type=int, default=CONSOLE_PORT,
                        help=f'TCP port of the console on 127.0.0.1 (default {CONSOLE_PORT}; 0: any free port)')
    parser.add_argument('--console-token-file', type=Path, default=None,
                        help="a file (mode 0600) whose first line is the token the console's every request "
                             'must carry (default none: this machine only); the URL printed leaves it out')
    parser.add_argument('--domain-id', type=int, default=None,
                        help=f'ROS domain of the graph, held for the run: exit 2 when another graph on this '
                             f'machine holds it (default {DEFAULT_DOMAIN}, or the next free one)')
    parser.add_argument('--output-dir', type=Path, default=None,
                        help=f'where everything the run writes goes: the node logs, the bag, ... (default {output_root}/<time>)')


def output_folder(output_dir, output_root):
    """``output_dir``, or ``output_root/<time>``; made if missing."""
    output = output_dir or Path(output_root) / datetime.now().strftime('%Y%m%d-%H%M%S')
    output.mkdir(parents=True, exist_ok=True)
    return output


def take_graph(args, output_root):
    """What a graph's ``main`` takes first: the discovery default (this machine only, unless the user
    opted in), its ROS domain (``args.domain_id`` set to it) and its output folder. (domain lock, output
    folder): keep the lock until the graph is done; None when the domain is held (said on stderr)."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        args.domain_id, domain_lock = hold_graph_domain(args.domain_id)
    except DomainHeld as exc:
        print(f'--domain-id: {exc}', file=sys.stderr)
        return None
    return domain_lock, output_folder(args.output_dir, output_root)


class Outcome(enum.Enum):
    DONE = 'done'                # the watch returned
    INTERRUPTED = 'interrupted'  # Ctrl-C or SIGTERM
    FAILED = 'failed'            # a process died or a wait timed out: printed


def _interrupt(signum, frame):
    raise KeyboardInterrupt   # SIGTERM stops the graph as Ctrl-C does, and so does SIGINT when it came ignored


def run_graph(domain_id, processes, log_dir, watch, name):
    """Start ``processes`` in ``domain_id`` (their logs in ``log_dir``), print the console's URL
    when there is one, then run ``watch(graph)``; always stop every process (SIGINT, each node's
    safe-state shutdown, then SIGKILL after a grace period). Returns the Outcome; a failure is
    printed at once, before the processes are stopped, as ``<name> failed: ...``."""
    graph = ProcessGroup(domain_id, log_dir)
    Path(log_dir).mkdir(parents=True, exist_ok=True)
    previous = signal.signal(signal.SIGTERM, _interrupt)
    # started in the background of a non-interactive shell, SIGINT comes ignored: Ctrl-C and
    # `kill -INT` must stop the graph however it was started
    previous_interrupt = signal.signal(signal.SIGINT, _interrupt)
    try:
        start_processes(graph, processes)
        console = next((p for p in graph.processes if p.name == CONSOLE), None)
        if console is not None:
            url = console_url(graph, console)
            token = (CONSOLE_TOKEN_WORDS.search(console.output()) or [None, ''])[1]
            print(f'console: {url}  (open it in a browser{"; " + token if token else ""})', flush=True)
        watch(graph)
        return Outcome.DONE
    except AssertionError as exc:
        print(f'{name} failed: {exc}', file=sys.stderr)
        return Outcome.FAILED
    except KeyboardInterrupt:
        return Outcome.INTERRUPTED
    finally:
        graph.close()
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_interrupt)


class StatusLine:
    """One line refreshed in place on a terminal; a line every few seconds into a log."""

    def __init__(self, out):
        self.out = out
        self.interactive = out.isatty()
        self.period = 0.1 if self.interactive else 5.0
        self.last = -math.inf

    def show(self, elapsed, state, progress, real_time_factor=None, handle=None):
        """``handle``: the driver's words on the handle (its bus diagnostic), when it has some."""
        if elapsed - self.last < self.period:
            return
        self.last = elapsed
        if state is None or state.mode == CatheterState.MODE_WAITING:
            text = 'waiting for catheter_state'
        else:
            bends = ' '.join(f'seg{i + 1} {math.degrees(s.bend_angle):5.1f}deg' for i, s in enumerate(state.measured))
            text = f'{bends}  ins {1000 * state.insertion_measured:6.1f}mm  {state.mode:<6}'
        if progress is not None:
            text += f'  targets {sum(progress.reached)}/{len(progress.targets)}'
        if real_time_factor is not None and math.isfinite(real_time_factor):
            text += f'  rtf {real_time_factor:.1f}x'
        if handle:
            text += f'  handle: {handle}'
        line = f't={elapsed:6.1f}s  {text}'
        self.out.write(f'\r{line}\033[K' if self.interactive else f'{line}\n')
        self.out.flush()

    def close(self):
        if self.interactive:
            self.out.write('\n')

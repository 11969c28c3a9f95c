"""Start and stop the node processes of a graph, as a launch file would, in plain Python.

Used by the demo (the whole graph on the simulator in one command) and by the
tests. Each process gets its own session (process group), its output goes
to a file, and stopping is always SIGINT first (the node's safe-state
shutdown), then SIGKILL after a grace period.
"""

import ctypes
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml

from catheter_harness.waiting import wait_until

PACKAGES = ('catheter_kinematics', 'catheter_driver', 'catheter_teleop', 'catheter_navigation', 'catheter_console',
            'catheter_sim', 'catheter_bringup', 'catheter_evaluation', 'catheter_bags')


PR_SET_PDEATHSIG = 1  # linux/prctl.h
try:  # looked up here, not in the forked child, where other threads may hold the loader's lock
    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux
    _prctl = None


def _die_with_parent():
    """In the child, before exec: get SIGTERM when the process that started us dies.

    So a graph never outlives its launcher, even one killed with SIGKILL
    (where no cleanup of ours runs). SIGTERM gives each node its safe-state
    shutdown; the setting survives the ROS wheels' re-exec.
    """
    if _prctl is not None:
        _prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    # A launcher run in the background of a non-interactive shell (CI, a script's `&`) ignores
    # SIGINT, and an ignored signal stays ignored across exec: a Python program started from it
    # would never see the SIGINT it is stopped with (rclpy's nodes install their own handler)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def find_executable(name):
    """Path of a node executable: the venv's bin, else ``<prefix>/lib/<package>/`` (colcon)."""
    if os.path.isabs(name):
        return name
    venv_bin = Path(sys.executable).parent / name
    if venv_bin.is_file():
        return str(venv_bin)
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_prefix
        for package in PACKAGES:
            try:
                candidate = Path(get_package_prefix(package)) / 'lib' / package / name
            except PackageNotFoundError:
                continue
            if candidate.is_file():
                return str(candidate)
    except ImportError:
        pass
    found = shutil.which(name)
    if found is None:
        raise FileNotFoundError(f'no executable {name!r} in {venv_bin.parent}, the ament index or PATH')
    return found


class NodeProcess:
    """One started entry point."""

    def __init__(self, name, command, popen, log_path, expect_exit):
        self.name = name
        self.command = command
        self.popen = popen
        self.log_path = log_path
        self.expect_exit = expect_exit

    @property
    def pid(self):
        return self.popen.pid

    @property
    def returncode(self):
        return self.popen.poll()

    def alive(self):
        return self.popen.poll() is None

    def output(self):
        try:
            return self.log_path.read_text(errors='replace')
        except FileNotFoundError:
            return ''

    def wait(self, timeout):
        """Wait for the process to exit; returns its exit code."""
        return self.popen.wait(timeout=timeout)


# s a process may take to make its ready files (a venv process on a busy 2-core machine)
READY_TIMEOUT = 30.0


class ProcessGroup:
    """Starts and stops the processes of one graph, in one ROS domain."""

    def __init__(self, domain_id, log_dir, grace=5.0):
        self.domain_id = domain_id  # None: the caller's ROS_DOMAIN_ID
        self.log_dir = Path(log_dir)
        self.grace = grace
        self.processes = []

    def environment(self, extra=None):
        env = dict(os.environ)
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        if self.domain_id is not None:
            env['ROS_DOMAIN_ID'] = str(self.domain_id)
        env.update(PYTHONUNBUFFERED='1', RCUTILS_LOGGING_BUFFERED_STREAM='0',
                   RCUTILS_COLORIZED_OUTPUT='0')
        env.update(extra or {})
        return env

    def start(self, executable, params=None, args=(), ros_args=(), name=None, env=None,
              expect_exit=False, stdin=subprocess.DEVNULL, prefix=(), ready=()):
        """Start a node executable by name (see find_executable) or path.

        ``params`` become a parameter file for every node of the process;
        ``args`` come before ``--ros-args``, ``ros_args`` after it. Returns
        the NodeProcess; ``expect_exit`` marks one a test expects to end.
        ``prefix`` is a command that execs the node (``ip netns exec NS``).
        ``ready``: files whose existence says the process is ready (the
        emulator's link and control socket); start() waits for them, at most
        READY_TIMEOUT s.
        """
        name = name or f'{Path(executable).name}-{len(self.processes)}'
        command = [*prefix, find_executable(executable), *args]
        tail = list(ros_args)
        if params:
            params_file = self.log_dir / f'{name}.params.yaml'
            params_file.write_text(yaml.safe_dump({'/**': {'ros__parameters': params}}))
            tail += ['--params-file', str(params_file)]
        if tail:
            command += ['--ros-args', *tail]
        log_path = self.log_dir / f'{name}.log'
        with open(log_path, 'wb') as log:
            popen = subprocess.Popen(command, stdin=stdin, stdout=log, stderr=subprocess.STDOUT,
                                     env=self.environment(env), start_new_session=True,
                                     preexec_fn=_die_with_parent)
        process = NodeProcess(name, command, popen, log_path, expect_exit)
        self.processes.append(process)
        self._wait_ready(process, [Path(path) for path in ready])
        return process

    def _wait_ready(self, process, paths):
        self.wait_until(lambda: all(path.exists() for path in paths), READY_TIMEOUT,
                        f'{process.name} to make {" / ".join(map(str, paths))}')

    def wait_until(self, condition, timeout, what):
        """The one bounded wait (waiting.wait_until), failing at once, with every process's
        output, when a process ended unexpectedly."""
        def check_alive_then_sleep(seconds):
            self.check_alive()
            time.sleep(seconds)
        return wait_until(condition, timeout, what, between=check_alive_then_sleep, detail=self.report)

    def check_alive(self):
        """Raise AssertionError, with the output, if a process ended unexpectedly."""
        for process in self.processes:
            if not process.expect_exit and not process.alive():
                raise AssertionError(
                    f'{process.name} exited with code {process.returncode}\n{self.report()}')

    def send_signal(self, process, signum):
        """Send ``signum`` to the process group of ``process``."""
        if process.alive():
            try:
                os.killpg(process.pid, signum)
            except ProcessLookupError:
                pass

    def kill(self, process, signum=signal.SIGKILL):
        """Kill ``process`` (SIGKILL by default) and reap it; it may end now."""
        process.expect_exit = True
        self.send_signal(process, signum)
        try:
            process.popen.wait(timeout=self.grace)
        except subprocess.TimeoutExpired:
            self.send_signal(process, signal.SIGKILL)
            process.popen.wait(timeout=self.grace)

    def stop(self, process):
        """SIGINT, then SIGKILL after the grace period. Returns the exit code."""
        process.expect_exit = True
        if process.alive():
            self.send_signal(process, signal.SIGINT)
            try:
                process.popen.wait(timeout=self.grace)
            except subprocess.TimeoutExpired:
                self.send_signal(process, signal.SIGKILL)
                process.popen.wait(timeout=self.grace)
        return process.returncode

    def close(self):
        # SIGINT everyone first, so a safe-state shutdown of one node (the
        # driver) does not wait behind another's grace period.
        for process in self.processes:
            process.expect_exit = True
            self.send_signal(process, signal.SIGINT)
        deadline = time.monotonic() + self.grace
        for process in self.processes:
            try:
                process.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.send_signal(process, signal.SIGKILL)
                process.popen.wait(timeout=self.grace)

    def report(self):
        """Every process's command, state and output, for a failure message."""
        parts = []
        for process in self.processes:
            state = 'running' if process.alive() else f'exit code {process.returncode}'
            parts.append(f'----- {process.name} ({state}): {" ".join(process.command)}\n'
                         f'{process.output().rstrip()}')
        return '\n'.join(parts)

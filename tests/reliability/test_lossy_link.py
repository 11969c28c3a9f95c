"""Operator and robot across a lossy, congested link: how a hospital network fails.

The graph of test_two_hosts.py (tests/reliability/across_link.py: joystick_node on a fake
pad in the operator's namespace; dxl_emulator, driver_node and kinematics_node in the
robot's, joined by a veth pair), with the link impaired while it stays up
(tests/reliability/netns.py: nftables drops packets at random or all of them, a tbf qdisc
throttles it):

- 5 %, 20 % and 50 % random loss each way;
- the link throttled to 128 kbit/s each way, less than the graph's own traffic (about
  240 kbit/s each way: joystick_node's 50 Hz commands to kinematics_node and to the robot
  side's observer, as to a recorder, rack_command to the operator side's, as to a console),
  alone and shared with other traffic (a UDP stream from the operator's side at twice the
  link's rate): packets queue (up to THROTTLE_LATENCY), then are dropped;
- a 2 s blackout (every packet dropped, the link up) while the deadman is held.

The operator holds the deadman with the left stick going round a circle (every command a
direction of its own, see below) and presses again whenever the catheter stops, as a
clinician would, until the phase ends; then lets go. Each case prints a row (pytest -s)
and writes ``lossy_link.json`` into its tmp dir (all rows into ``lossy_link.json`` next to
it):

- the load on the link each way (kbit/s, what got through);
- moves: the share of kinematics_node's ticks in the phase that moved the racks, how often
  the operator pressed (a press after the first: the robot held, after a command timeout,
  and only a fresh press re-arms it), and the command timeouts in motion kinematics_node
  logged;
- age at motion: from a command's header stamp (joystick_node's clock) to the rack_command
  tick it moved (kinematics_node's clock; CLOCK_REALTIME is one clock for the namespaces of
  one machine), p50 and max. Resolved-rate control integrates a bend rate, so a rack_command
  step carries the direction of the command that made it, and each pad setting is a
  direction of its own: the step's direction names the command (the operator side's
  observer records every command joystick_node published, stamps included). A setting the
  joystick sent twice leaves a range: the newest such command is the age (the motion
  is explained by it), the oldest bounds it (``age_bound``);
- release -> still: from letting go to the last motion of the measured racks;
- the robot's link diagnostic (``kinematics_node: link``): largest age and gap it reported
  in the phase, and the share of its reports that warned.

Asserted: no rack_command step is explained only by a command older than command_timeout;
every moving step is explained by some command; after the release the racks are still
within COMMAND_TIMEOUT + HOLD_BOUND; in the blackout rack_command moves for at most
command_timeout after it began (the measured racks within the same bound as after a
release), and nothing moves, when the link comes back, until a fresh deadman press, which
moves them. The rest is reported.
"""

import json
import math
import sys
import threading
import time

import numpy as np
import pytest

from catheter_kinematics import robot as robot_description
from catheter_kinematics.model import CatheterModel

from tests.reliability import cross_traffic
from tests.reliability.across_link import start_across_link
from tests.reliability.netns import ROBOT_ADDRESS, cannot_impair_links
from tests.reliability.robot_graph import (AXIS_FULL, COMMAND_TIMEOUT, DEADMAN, HOLD_BOUND, LX, METRES_PER_TICK,
                                           TRIGGERS_AT_REST, last_motion)
from catheter_teleop.fake_pad import FakePad

LY = 1                     # left stick y: segment 1's v (xbox mapping)
STICK_RADIUS = 0.5         # fraction of full deflection: 0.22 rad/s of segment 1 (deadzone 0.12)
STICK_PERIOD = 3.0         # s per turn of the stick: the bends go round a circle 0.2 rad across
PAD_INTERVAL = 0.005       # s between pad settings: more than one per joystick_node tick (20 ms)
PHASE = 5.0                # s the operator steers in each case
REACT = 0.6                # s without motion, deadman held, after which the operator presses again
RELEASE_WATCH = 1.5        # s watched after letting go
BLACKOUT = 2.0             # s
THROTTLE_RATE = '128kbit'  # each way
THROTTLE_LATENCY = 0.5     # s a packet may queue before the throttle drops it
# 1 - cos between a step and the command it carries: 2e-16 measured (rounding); two stick
# settings differ by more than the pad's resolution, 6e-5 rad at STICK_RADIUS: 1 - cos > 1e-9
SAME_DIRECTION = 1e-12
STILL = METRES_PER_TICK / 2
LINK_STATUS = 'kinematics_node: link'

ROBOT_TOPICS = ('joint_states', 'rack_command', 'bend_velocity', 'diagnostics')
OPERATOR_TOPICS = ('rack_command', 'bend_velocity')   # bend_velocity: what joystick_node published
ROWS = []                                             # every case's row, for the table at the end


def realtime_ns(monotonic):
    """CLOCK_REALTIME (ns, the nodes' clock) of a CLOCK_MONOTONIC reading (s): both are one
    clock for every namespace of this machine."""
    return int(monotonic * 1e9) + time.time_ns() - time.monotonic_ns()


def decoder_model():
    """kinematics_node's model with its default robot (the graph runs the defaults)."""
    return CatheterModel(robot_description.from_dict(dict(robot_description.DEFAULTS)))


def command_rates(values):
    """bend_velocity values as the observer writes them (u rates, v rates, insertion rate) ->
    the configuration rates (u1, v1, u2, ...), rad/s."""
    n = (len(values) - 1) // 2
    return np.column_stack([values[:n], values[n:2 * n]]).ravel()


def steps_and_ages(published, rack_commands, model):
    """Which command moved each rack_command step, and its age at that tick.

    ``published``: (stamp ns, values) of every command joystick_node published;
    ``rack_commands``: (stamp ns, positions) of consecutive rack_commands. Returns
    (moving, ages, bounds, unexplained): the number of steps that moved, per moving step the
    age (s) of the newest command of the step's direction stamped before the tick and the
    age of the oldest one with the same values just before it, and the (stamp, best 1 - cos)
    of the steps that no command explains.
    """
    moving_commands = [(s, command_rates(v)) for s, v in published if np.any(command_rates(v) != 0.0)]
    stamps = np.array([s for s, _ in moving_commands], dtype=np.int64)
    rates = np.array([r for _, r in moving_commands]).reshape(len(moving_commands), -1)
    units = rates / np.linalg.norm(rates, axis=1)[:, None] if len(rates) else rates
    moving, ages, bounds, unexplained = 0, [], [], []
    for (_, before), (tick, after) in zip(rack_commands, rack_commands[1:]):
        if np.max(np.abs(np.subtract(after, before))) <= 1e-12:
            continue
        moving += 1
        step = model.configuration_from_racks(after) - model.configuration_from_racks(before)
        direction = step / np.linalg.norm(step)
        misfit = 1.0 - units @ direction if len(units) else np.array([])
        candidates = np.flatnonzero((misfit <= SAME_DIRECTION) & (stamps <= tick))
        if candidates.size == 0:
            unexplained.append((tick, float(misfit.min()) if misfit.size else None))
            continue
        newest = int(candidates[np.argmax(stamps[candidates])])
        oldest = newest
        while oldest > 0 and np.array_equal(rates[oldest - 1], rates[newest]):
            oldest -= 1
        ages.append((tick - stamps[newest]) * 1e-9)
        bounds.append((tick - stamps[oldest]) * 1e-9)
    return moving, ages, bounds, unexplained


class CircleOperator:
    """The operator's hand: the deadman, and the left stick going round a circle.

    A thread sets the stick every PAD_INTERVAL while the deadman is held; each press starts
    the circle where it bends the catheter back towards straight (so that presses never
    add up to a bend limit), from the direction the commands take (calibrated on the first
    press from what joystick_node published).
    """

    def __init__(self, pad):
        self.pad = pad
        self.lock = threading.Lock()
        self.turning_since = None        # monotonic s, start of the circle; None: stick centred
        self.phase0 = 0.0
        self.signs = None                # (u, v) sign of the commands per stick (x, y)
        self.presses = 0
        self.stopping = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self.stopping.wait(PAD_INTERVAL):
            with self.lock:
                if self.turning_since is not None:
                    self._set_stick(self.phase0 + 2 * math.pi * (time.monotonic() - self.turning_since)
                                    / STICK_PERIOD)

    def _set_stick(self, angle):
        radius = STICK_RADIUS * AXIS_FULL
        self.pad.axis(LX, round(radius * math.cos(angle)))
        self.pad.axis(LY, round(radius * math.sin(angle)))

    def press(self, configuration):
        """A fresh deadman press, the stick turning from where it bends ``configuration``
        (the commanded one, rad) back towards straight."""
        self.release()
        time.sleep(0.1)
        with self.lock:
            self.phase0 = self._start_angle(configuration)
            self.turning_since = time.monotonic()
            self._set_stick(self.phase0)
            self.pad.button(DEADMAN, True)
            self.presses += 1

    def release(self):
        with self.lock:
            self.pad.button(DEADMAN, False)
            self.turning_since = None
            self.pad.axis(LX, 0)
            self.pad.axis(LY, 0)

    def calibrate(self, published_values):
        """The signs from a command published while the stick was near its first angle (pi/4)."""
        rates = command_rates(published_values)
        self.signs = (float(np.sign(rates[0])), float(np.sign(rates[1])))

    def _start_angle(self, configuration):
        q = np.asarray(configuration[:2], dtype=float)
        if self.signs is None or np.linalg.norm(q) < 1e-6:
            return math.pi / 4
        s_u, s_v = self.signs
        inward = -q / np.linalg.norm(q)
        sense = s_u * s_v          # the commands turn counter-clockwise with the stick, or mirrored
        # centre of the circle towards straight: the first direction is inward turned back 90 deg
        first = np.array([sense * inward[1], -sense * inward[0]])
        return math.atan2(s_v * first[1], s_u * first[0])

    def stop(self):
        self.stopping.set()
        self.thread.join(timeout=5.0)


class LinkCase:
    """One case's graph, operator and link."""

    def __init__(self, hosts, graph, tmp_path, link, operator, model):
        self.hosts, self.graph, self.tmp_path = hosts, graph, tmp_path
        self.link, self.operator, self.model = link, operator, model
        self.robot = link.robot
        self._read_to, self._rack_commands = 0, []

    def begin(self):
        """The phase starts: returns its start (monotonic s) and notes the link's counters."""
        self.sent_at_start = self.hosts.sent()
        self.started = time.monotonic()
        return self.started

    def rack_commands(self, since=-float('inf')):
        """(observer time, positions, stamp ns) of the robot's rack_command, read on from
        where the last call stopped (the operator asks 20 times a second)."""
        try:
            with open(self.robot.path, 'rb') as stream:
                stream.seek(self._read_to)
                data = stream.read()
        except FileNotFoundError:
            data = b''
        complete = data.rfind(b'\n') + 1
        self._read_to += complete
        for line in data[:complete].splitlines():
            record = json.loads(line) if b'"rack_command"' in line else None
            if record and record[1] == 'rack_command':
                self._rack_commands.append((record[0], record[2], record[3]))
        return [r for r in self._rack_commands if r[0] > since]

    def moving_ticks(self, since_ns):
        """Stamps (ns) of the rack_commands stamped after ``since_ns`` that moved a rack."""
        records = [r for r in self.rack_commands() if r[2] > since_ns]
        return [b[2] for a, b in zip(records, records[1:]) if np.max(np.abs(np.subtract(b[1], a[1]))) > 1e-12]

    def commanded_configuration(self):
        records = self.rack_commands()
        return self.model.configuration_from_racks(records[-1][1]) if records else np.zeros(4)

    def moved_since(self, since):
        records = self.rack_commands(since)
        return any(np.max(np.abs(np.subtract(b[1], a[1]))) > 1e-12 for a, b in zip(records, records[1:]))

    def press(self):
        self.operator.press(self.commanded_configuration())
        if self.operator.signs is None:
            pressed = time.monotonic()
            first = self.link.operator.wait(
                lambda: [v for _, v, _ in self.link.operator.stamped('bend_velocity', pressed)
                         if np.any(command_rates(v) != 0.0)], 10.0, 'the first command that moves')
            self.operator.calibrate(first[0])

    def steer(self, seconds):
        """Steer for ``seconds``, pressing again whenever the catheter stopped for REACT s."""
        self.press()
        pressed = time.monotonic()
        end = pressed + seconds
        while time.monotonic() < end:
            time.sleep(0.05)
            self.graph.check_alive()
            now = time.monotonic()
            if now - pressed > REACT and not self.moved_since(now - REACT):
                self.press()
                pressed = time.monotonic()

    def measure(self, case, start, released, until, extra=None):
        """The case's row from the records of [start, until] (monotonic s)."""
        published = [(stamp, v) for _, v, stamp in self.link.operator.stamped('bend_velocity')]
        # every step is checked, those after the release too; the share moving is the phase's
        ticks = [(stamp, v) for t, v, stamp in self.rack_commands() if start <= t <= until]
        _, ages, bounds, unexplained = steps_and_ages(published, ticks, self.model)
        ticks = [(stamp, v) for t, v, stamp in self.rack_commands() if start <= t <= released]
        moving = steps_and_ages(published, ticks, self.model)[0]
        sent = np.subtract(self.hosts.sent(), self.sent_at_start) / (time.monotonic() - self.started)
        joint_states = [(t, v) for t, v in self.robot.records('joint_states', start - 0.1)]
        times, samples = [t for t, _ in joint_states], [v for _, v in joint_states]
        still_after = last_motion(times, samples, released, STILL) - released
        reports = [values for t, statuses in self.robot.records('diagnostics', start) if t <= released
                   for values in statuses if values[0] == LINK_STATUS]
        link_ages = [float(r[3]['age_max_s']) for r in reports if r[3].get('age_max_s')]
        link_gaps = [float(r[3]['gap_max_s']) for r in reports if r[3].get('gap_max_s')]
        row = {
            'case': case,
            'ticks': max(len(ticks) - 1, 0), 'moving_ticks': moving,
            'moving_share': moving / max(len(ticks) - 1, 1),
            'presses': self.operator.presses,
            # on the link, to the robot / to the operator
            'load_kbit_s': [round(bytes_s * 8 / 1000, 1) for bytes_s, _ in sent],
            'load_packets_s': [round(packets_s, 1) for _, packets_s in sent],
            'timeouts': self.link.kinematics.output().count('command timeout in motion'),
            'age_p50_s': float(np.median(ages)) if ages else None,
            'age_max_s': max(ages) if ages else None,
            'age_bound_max_s': max(bounds) if bounds else None,
            'unexplained_steps': unexplained,
            # segment 1's largest commanded bend, rad: the circles stay away from its limit (0.66)
            'bend_max_rad': max((float(np.hypot(*self.model.configuration_from_racks(v)[:2])) for _, v in ticks),
                                default=0.0),
            'release_to_still_s': still_after,
            'link_age_max_s': max(link_ages) if link_ages else None,
            'link_gap_max_s': max(link_gaps) if link_gaps else None,
            'link_reports': len(reports),
            'link_warn_share': sum(r[1] == 1 for r in reports) / max(len(reports), 1),
            'link_messages': sorted({r[2] for r in reports if r[1] == 1})[:5],
            **(extra or {}),
        }
        (self.tmp_path / 'lossy_link.json').write_text(json.dumps(row, indent=2))
        ROWS.append(row)
        _write_all(self.tmp_path.parent / 'lossy_link.json')
        print(f'\n{_header()}\n{_row_text(row)}')
        return row

    def assert_safe(self, row):
        assert not row['unexplained_steps'], (
            f"rack_command steps no published command explains: {row['unexplained_steps'][:5]}\n{self.graph.report()}")
        if row['age_max_s'] is not None:
            assert row['age_max_s'] <= COMMAND_TIMEOUT, (
                f"a command {row['age_max_s']:.3f} s old moved a rack (command_timeout {COMMAND_TIMEOUT} s)")
        assert row['release_to_still_s'] < COMMAND_TIMEOUT + HOLD_BOUND, (
            f"the racks moved {row['release_to_still_s']:.2f} s after the release")


def _ms(value):
    return '-' if value is None else f'{value * 1000:.0f}'


def _header():
    return ('case | link load kbit/s to robot / operator | moving ticks | presses | timeouts | '
            'age at motion p50 / max (bound) ms | release -> still s | link diag: age max / gap max ms, WARN share')


def _row_text(row):
    return (f"{row['case']} | {row['load_kbit_s'][0]:.0f} / {row['load_kbit_s'][1]:.0f} | "
            f"{row['moving_share']:.0%} of {row['ticks']} | {row['presses']} | "
            f"{row['timeouts']} | {_ms(row['age_p50_s'])} / {_ms(row['age_max_s'])} "
            f"({_ms(row['age_bound_max_s'])}) | {row['release_to_still_s']:.2f} | "
            f"{_ms(row['link_age_max_s'])} / {_ms(row['link_gap_max_s'])}, {row['link_warn_share']:.0%}")


def _write_all(path):
    try:
        path.write_text(json.dumps(ROWS, indent=2))
    except OSError:
        pass


@pytest.fixture(scope='module', autouse=True)
def table():
    yield
    if ROWS:
        print('\n\nlossy link\n' + _header() + '\n' + '\n'.join(_row_text(r) for r in ROWS))


@pytest.fixture(scope='module')
def nft():
    """Namespaces and nft, or a skip saying what is missing (in CI a skip fails)."""
    reason = cannot_impair_links()
    if reason:
        pytest.skip(reason)


@pytest.fixture
def session(nft, two_hosts, graph, tmp_path):
    pad = FakePad(tmp_path / 'js0')
    pad.plug(init_axes=TRIGGERS_AT_REST)
    model = decoder_model()
    operator = CircleOperator(pad)
    try:
        link = start_across_link(two_hosts, graph, tmp_path, pad, robot_topics=ROBOT_TOPICS,
                                 operator_topics=OPERATOR_TOPICS)
        yield LinkCase(two_hosts, graph, tmp_path, link, operator, model)
    finally:
        operator.stop()
        pad.unplug()


@pytest.mark.parametrize('percent', [5, 20, 50])
def test_random_loss_each_way(session, percent):
    session.hosts.set_loss(percent)
    start = session.begin()
    session.steer(PHASE)
    session.operator.release()
    released = time.monotonic()
    time.sleep(RELEASE_WATCH)
    dropped = session.hosts.dropped()
    session.hosts.set_loss(0)
    row = session.measure(f'{percent} % loss each way', start, released, time.monotonic(),
                          {'dropped_packets': dropped})
    session.assert_safe(row)


@pytest.mark.parametrize('shared', [False, True], ids=['alone', 'shared'])
def test_throttled_link(session, shared):
    hosts = session.hosts
    # the pad's signs, learnt on the clear link: on the throttled one the teleop may never arm (it
    # arms only on a catheter_state that shows its zero in force, and the state queues there too)
    session.press()
    session.operator.release()
    hosts.throttle(THROTTLE_RATE, latency=THROTTLE_LATENCY)
    if shared:
        # another user of the link: twice its rate, from the operator's side to the robot's
        session.graph.start(sys.executable, args=[cross_traffic.__file__,
                                                  f'{ROBOT_ADDRESS}:{cross_traffic.DISCARD_PORT}', '256000'],
                            name='cross_traffic', prefix=hosts.prefix(hosts.operator))
    time.sleep(1.0)   # the queue fills
    start = session.begin()
    session.steer(PHASE)
    session.operator.release()
    released = time.monotonic()
    time.sleep(RELEASE_WATCH)
    sent = hosts.throttle_sent()
    row = session.measure(f"128 kbit/s{', shared' if shared else ''}", start, released, time.monotonic(),
                          {'throttle_drops': hosts.throttle_drops(), 'throttle_sent': sent})
    print(f"throttle: dropped {row['throttle_drops']} packets, sent {sent} (to the robot, to the operator)")
    session.assert_safe(row)


def test_blackout_while_the_deadman_is_held_holds_and_resumes_only_on_a_fresh_press(session):
    hosts, robot = session.hosts, session.robot
    start = session.begin()
    session.press()
    robot.wait(lambda: session.moved_since(start), 15.0, 'the racks moving')
    time.sleep(1.0)
    blackout_start, blackout_end = hosts.blackout(BLACKOUT)   # the operator holds on
    # From blackout_start on nothing crosses: the newest command across is older than it, so
    # kinematics_node's ticks move the racks until blackout_start + command_timeout at most.
    timed_out = realtime_ns(blackout_start) + int(COMMAND_TIMEOUT * 1e9)
    last_step = max(session.moving_ticks(realtime_ns(start)), default=0)
    assert last_step <= timed_out, f'rack_command moved {(last_step - timed_out) * 1e-9:.3f} s past the timeout'
    records = robot.records('joint_states', blackout_start - 0.1)
    times, samples = [t for t, _ in records], [v for _, v in records]
    hold = last_motion(times, samples, blackout_start, STILL) - blackout_start
    assert hold < COMMAND_TIMEOUT + HOLD_BOUND, f'the racks moved {hold:.2f} s into the blackout'
    held_since = blackout_start + COMMAND_TIMEOUT + HOLD_BOUND
    assert robot.still(held_since, blackout_end) <= STILL

    # the stream comes back (the operator still holds the deadman), and is ignored
    back = robot.wait(lambda: robot.records('bend_velocity', blackout_end), 30.0,
                      'commands after the blackout')[0][0]
    time.sleep(1.5)
    resumed = [t for t in session.moving_ticks(realtime_ns(start)) if t > timed_out]
    assert not resumed, f'{len(resumed)} rack_command steps after the blackout without a fresh press'
    assert robot.still(held_since, time.monotonic()) <= STILL
    assert 'holding, ignored bend_velocity' in session.link.kinematics.output()

    pressed = time.monotonic()
    session.press()
    robot.wait(lambda: session.moved_since(pressed), 15.0, 'the racks moving after a fresh press')
    time.sleep(0.5)
    session.operator.release()
    released = time.monotonic()
    time.sleep(RELEASE_WATCH)
    row = session.measure(f'{BLACKOUT:g} s blackout, held', start, released, time.monotonic(),
                          {'hold_after_blackout_s': hold, 'commands_back_after_s': back - blackout_end})
    print(f'blackout: last rack motion {hold:.3f} s after it began (rack_command: '
          f'{(last_step - realtime_ns(blackout_start)) * 1e-9:.3f} s); commands back {back - blackout_end:.2f} s '
          'after it ended, ignored until a fresh press')
    session.assert_safe(row)


def test_the_age_of_a_step_is_that_of_the_command_it_carries():
    """steps_and_ages on a made-up stream: every command a direction of its own, each tick
    moving by the newest command that arrived 30 ms after its stamp."""
    model = decoder_model()
    period = 20_000_000                                   # ns
    published = []
    for k in range(50):
        angle = 0.05 * k
        u, v = 0.2 * math.cos(angle), 0.2 * math.sin(angle)
        published.append((10 ** 12 + k * period, [u, 0.0, v, 0.0, 0.0]))
    published.insert(10, (published[9][0] + period // 2, published[9][1]))  # sent twice
    q = np.zeros(4)
    ticks = [(published[0][0], model.racks_from_configuration(q))]
    for k in range(1, 40):
        tick = published[0][0] + k * period + 7_000_000
        in_force = [p for p in published if p[0] + 30_000_000 <= tick][-1:]
        if in_force:
            q = q + command_rates(in_force[0][1]) * period * 1e-9
        ticks.append((tick, model.racks_from_configuration(q)))
    moving, ages, bounds, unexplained = steps_and_ages(published, ticks, model)
    assert not unexplained and moving == len(ages) > 30
    assert all(0.030 <= a < 0.050 for a in ages)
    assert all(b >= a for a, b in zip(ages, bounds)) and max(b - a for a, b in zip(ages, bounds)) == pytest.approx(0.01)
    # a step no command explains (another direction) is reported
    ticks.append((ticks[-1][0] + period, model.racks_from_configuration(q + np.array([0.0, 0.0, 0.01, 0.0]))))
    assert len(steps_and_ages(published, ticks, model)[3]) == 1

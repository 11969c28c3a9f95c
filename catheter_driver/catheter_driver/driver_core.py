"""The driver's logic, without rclpy: state machine, limits, goal writing, reconnect.

It drives a :class:`catheter_driver.bus.Bus`, from the zeros that a
:class:`catheter_driver.calibration.CalibrationKeeper` keeps, enters ``fault``
when a :class:`catheter_driver.faults.FaultDetector` finds one in the bus's
answers, and reconnects a lost port on a :class:`catheter_driver.backoff.Backoff`.

States (the ``state`` attribute, a :class:`catheter_common.names.HandleState`)::

    unconfigured --connect--> configured --enable--> enabled
         ^                        ^   ^                 |  \\
         |  port lost: reconnect  |   +---estop reset---+   estop --> estop
         +-- with backoff --------+                     |
                                  +--clear_fault-- fault <-- hardware error, or
                                                             bus errors > tolerance

- ``configured``: the servos answer, are configured, torque off; feedback
  is read every cycle (which also feeds the Bus Watchdog).
- ``enabled``: torque on; every cycle one Sync Write of goals. A goal is the
  commanded rack position, never more than ``max_step`` from the present
  position; a command beyond the travel is refused whole (the last target
  holds).
- ``estop``: torque held at the present position or released (a setting);
  only an explicit enable leaves it.
- ``fault``: a servo reports a hardware error, or the bus failed for longer
  than the error tolerance. Torque is switched off (best effort). A
  hardware error is seen within the cycle: every feedback status carries the
  servo's Alert bit, and the driver then reads that servo's Hardware Error
  Status(70) at once (the slow status read would say it up to
  ``status_period`` later). Each entry into ``fault`` is one report
  (:meth:`DriverCore.take_fault`); a persisting alert does not repeat it. A lost
  port is closed and reopened with exponential backoff; when it answers
  again the driver re-identifies, re-configures and, if it was enabled,
  resumes from the measured positions. A hardware error needs
  ``clear_fault`` (REBOOT, re-configure, restart from measured positions).

"recovered" means ``configured`` (or ``enabled``) again after a fault.
Times are seconds from the caller's clock.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Optional, Sequence, Union

import numpy as np

from catheter_common.joint_command import check_travel
from catheter_common.names import HandleState
from catheter_driver import control_table as ct
from catheter_driver.backoff import Backoff
from catheter_driver.bus import Bus, BusConfig, BusError, Feedback, ServoStatus
from catheter_driver.calibration import CalibrationKeeper
from catheter_driver.faults import Counters, Fault, FaultDetector


OPERATING_MODES = {
    'current_based_position': ct.OperatingMode.CURRENT_BASED_POSITION,
    'extended_position': ct.OperatingMode.EXTENDED_POSITION,
}


@dataclass(frozen=True)
class DriverSettings:
    """Everything the core needs, in SI units (see driver_node's parameters)."""

    names: Sequence[str]
    ids: Sequence[int]
    # m of rack (or stage) per rad of the servo: a pinion's pitch radius; one or per actuator
    radius: Union[float, Sequence[float]]
    directions: Sequence[int]
    # goals stay in [-travel, travel] m, or per actuator in its own (lower, upper) m
    travel: Union[float, Sequence[tuple[float, float]]]
    max_step: float               # largest goal lead over the present position, m
    bus_config: BusConfig
    operating_mode: str
    calibration_file: str
    error_tolerance: float = 0.5  # s of consecutive bus errors before a fault
    status_period: float = 0.5    # s between hardware-error/voltage/temperature reads
    estop_torque_off: bool = False
    # True (driver_node's stepping 'event'): a new command's goals are written at once, and a
    # cycle after such a write writes goals only if they changed since (goals that follow the
    # present position move on); a cycle without one writes them again, as a lost Sync Write
    # (no status reply says so) must not stand. False: one Sync Write of goals every cycle.
    goals_on_command: bool = False
    backoff_initial: float = 0.25
    backoff_max: float = 4.0

    def __post_init__(self):
        self._limits()   # a bad travel fails here, not in the first cycle

    @functools.cached_property
    def lower(self) -> np.ndarray:
        return self._limits()[0]

    @functools.cached_property
    def upper(self) -> np.ndarray:
        return self._limits()[1]

    def _limits(self) -> np.ndarray:
        n = len(self.names)
        if np.ndim(self.travel) == 0:
            return np.array([[-self.travel] * n, [self.travel] * n], dtype=float)
        limits = np.asarray(self.travel, dtype=float)
        if limits.shape != (n, 2):
            raise ValueError(f'travel: {limits.shape} for {n} actuators, expected one '
                             '(lower, upper) pair each')
        return limits.T.copy()


@dataclass
class Measurement:
    """One cycle's rack state, actuator order: m, m/s, A."""

    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class DriverCore:
    """Drives the servos of one bus; the node calls :meth:`cycle` at its rate.

    Its collaborators: ``calibration`` (a :class:`CalibrationKeeper`: the zeros it drives
    from, and the converter counting from them) and ``faults`` (a :class:`FaultDetector`:
    what of the bus's answers is a fault, and why).
    """

    def __init__(self, bus: Bus, settings: DriverSettings, log=print):
        self.bus = bus
        self.settings = settings
        self.log = log
        n = len(settings.names)
        if len(settings.ids) != n or len(settings.directions) != n:
            raise ValueError(f'{n} names, {len(settings.ids)} ids and '
                             f'{len(settings.directions)} directions must match')
        self.state = HandleState.UNCONFIGURED
        self.fault_reason = ''
        self.calibration = CalibrationKeeper(
            settings.calibration_file, settings.names, settings.ids, settings.operating_mode,
            settings.radius, settings.directions,
            reach=np.maximum(np.abs(settings.lower), np.abs(settings.upper)), log=log)
        self.counters = Counters()
        self.faults = FaultDetector(bus, self.counters, settings.names, settings.lower,
                                    settings.upper, settings.bus_config.current_limit,
                                    settings.error_tolerance, settings.status_period, log=log)
        self.target: Optional[np.ndarray] = None      # commanded rack positions, m
        self._written: Optional[np.ndarray] = None    # the goal ticks last written
        self._written_by_command = False              # ... by command(), since the last cycle
        self.raw: Optional[Feedback] = None           # the last feedback read
        self._present_of: Optional[tuple] = None      # (Feedback, converter) of _present
        self._present: Optional[np.ndarray] = None
        self._resume_enabled = False
        self._reconnect = Backoff(settings.backoff_initial, settings.backoff_max)
        self._faults_reported = 0

    @property
    def calibrated(self) -> bool:
        return self.calibration.calibrated

    @property
    def calibration_problem(self) -> str:
        return self.calibration.problem

    @property
    def status(self) -> dict[int, ServoStatus]:
        """The last status read of each servo, by ID."""
        return self.faults.status

    # --- connection ---
    def connect(self, now: float) -> None:
        """Open, identify, configure (torque off), check the calibration.

        Raises
        ------
        BusError
            On a port, identification or communication failure.
        """
        s = self.settings
        self.bus.open()
        try:
            self.bus.identify()
            fresh = self.bus.power_cycled()
            self.bus.configure(s.bus_config)
            self.raw = self.bus.read_feedback()
            self.calibration.check(self.raw.position, fresh)
            self.bus.mark_configured()
        except BusError:
            self.bus.close()
            raise
        self.state = HandleState.CONFIGURED
        self.faults.read_status_next()
        self.target = None
        self.log('info', f'connected to servos {list(s.ids)} on {self.bus.port_name} '
                         f'(fast sync read: {self.bus.fast_sync_read})')

    # --- services ---
    def enable(self, on: bool) -> tuple[bool, str]:
        if not on:
            if self.state in (HandleState.ENABLED, HandleState.ESTOP):
                try:
                    self.bus.set_torque(False)
                except BusError as error:
                    return False, f'torque off failed: {error}'
                self.state = HandleState.CONFIGURED
                self._resume_enabled = False
            return True, f'state {self.state}'
        if self.state == HandleState.ENABLED:
            return True, 'already enabled'
        if self.state not in (HandleState.CONFIGURED, HandleState.ESTOP):
            return False, f'cannot enable in state {self.state}: {self.fault_reason}'
        if not self.calibrated:
            return False, f'not calibrated: {self.calibration_problem}'
        try:
            self._start_from_measured()
            self.bus.set_torque(True)
        except BusError as error:
            return False, f'enable failed: {error}'
        self.state = HandleState.ENABLED
        self._resume_enabled = True
        return True, 'enabled, holding the measured positions'

    def _start_from_measured(self) -> None:
        """Goals and target := the measured positions: no jump when torque comes on."""
        self.raw = self.bus.read_feedback()
        self.bus.write_goals(self.raw.position.tolist())
        self._written = np.array(self.raw.position)
        self.target = self.calibration.converter.ticks_to_rack(self.raw.position)

    def estop(self) -> tuple[bool, str]:
        if self.state not in (HandleState.ENABLED, HandleState.CONFIGURED, HandleState.ESTOP):
            return False, f'no motion to stop in state {self.state}'
        self._resume_enabled = False
        try:
            if self.settings.estop_torque_off or self.state == HandleState.CONFIGURED:
                self.bus.set_torque(False)
            else:
                self.raw = self.bus.read_feedback()
                self.bus.write_goals(self.raw.position.tolist())
        except BusError as error:
            self._fault(Fault(f'estop: {error}'))
            return True, f'estop: bus failed ({error}); servos stop through the bus watchdog'
        self.state = HandleState.ESTOP
        self.target = None
        return True, 'estop: ' + ('torque off' if self.settings.estop_torque_off
                                  else 'holding position')

    def clear_fault(self, now: float) -> tuple[bool, str]:
        if self.state != HandleState.FAULT:
            return True, f'no fault (state {self.state})'
        try:
            if not self.bus.is_open:
                self.bus.open()
            self.bus.identify()
            before = self.bus.read_feedback().position
            for dxl_id in self.settings.ids:
                self.bus.reboot(dxl_id)
            after = self.bus.read_feedback().position
            self.bus.configure(self.settings.bus_config)
            self.bus.mark_configured()
            self.raw = self.bus.read_feedback()
        except BusError as error:
            return False, f'clear_fault failed: {error}'
        self.calibration.rebooted(before, after)
        self.state, self.fault_reason = HandleState.CONFIGURED, ''
        self.target = None
        self.faults.cleared()
        return True, 'rebooted and re-configured; torque off, call enable to resume'

    def calibrate(self) -> tuple[bool, str]:
        """Store the present ticks as the zeros (the catheter is straight now)."""
        if self.state != HandleState.CONFIGURED:
            return False, (f'calibrate needs torque off (state configured), state is {self.state}; '
                           'disable, straighten the catheter, calibrate')
        try:
            self.raw = self.bus.read_feedback()
        except BusError as error:
            return False, f'calibrate failed: {error}'
        try:
            zeros = self.calibration.calibrate(self.raw.position)
        except OSError as error:
            return False, f'cannot write {self.settings.calibration_file}: {error}'
        return True, f'zeros {zeros} written to {self.settings.calibration_file}'

    # --- commands ---
    def command(self, rack_m: np.ndarray, now: Optional[float] = None) -> None:
        """Set the target (m, actuator order, finite); with ``goals_on_command`` and ``now``
        (s), also write its goals at once (one Sync Write) rather than at the next cycle, but
        only while the last feedback read was clean: after a failed one the present position
        is stale (the servos moved on since), and the next clean cycle writes the goals.

        Raises BadCommand when a joint is beyond its travel: the whole command
        is refused and the last target, a safe state, holds (docs/design.md, safety rules).
        """
        lower, upper = self.settings.lower, self.settings.upper
        check_travel(self.settings.names, rack_m, lower, upper)
        if self.state != HandleState.ENABLED:
            return
        self.target = np.clip(rack_m, lower, upper)   # within the rounding
        if (self.settings.goals_on_command and now is not None
                and not self.faults.failing and not self.faults.beyond_travel(self.present())):
            try:
                self._written_by_command |= self._write_goals(changed_only=True)
            except BusError as error:
                self._bus_failed(now, error)

    def _write_goals(self, changed_only: bool) -> bool:
        """One Sync Write of :meth:`goal_ticks` (with ``changed_only``, none if they are
        what was last written); True if it wrote."""
        goals = self.goal_ticks()
        if changed_only and self._written is not None and np.array_equal(goals, self._written):
            return False
        self.bus.write_goals(goals.tolist())
        self._written = goals
        return True

    def goal_ticks(self) -> np.ndarray:
        """The next goals: the target, at most ``max_step`` from the present position."""
        present = self.present()
        step = np.clip(self.target - present, -self.settings.max_step, self.settings.max_step)
        goal = np.clip(present + step, self.settings.lower, self.settings.upper)
        return self.calibration.converter.rack_to_ticks(goal)

    # --- the cycle ---
    def cycle(self, now: float) -> Optional[Measurement]:
        """One control cycle; returns the measurement, or None when there is none."""
        if self.state == HandleState.UNCONFIGURED or (self.state == HandleState.FAULT
                                                       and not self.bus.is_open):
            self._try_reconnect(now)
            return None
        if self.state == HandleState.FAULT:
            return self._read_only(now)
        try:
            self.raw = self.bus.read_feedback()
            if self.raw.alert:
                # a hardware error, in this cycle's own status packets: no goal, torque off
                self._fault(self.faults.alert(self.raw.alert))
            else:
                self._drive(now)
        except BusError as error:   # a lost port too: _bus_failed tells them apart
            self._bus_failed(now, error)
            return None
        self.counters.cycles += 1
        self.faults.answered()
        return self.measurement()

    def _drive(self, now: float) -> None:
        """The rest of a cycle after a clean feedback read: goals, status, the travel check."""
        enabled = self.state == HandleState.ENABLED
        beyond = self.faults.beyond_travel(self.present()) if enabled else []
        if beyond:
            self.faults.read_status_next()   # a lost turn count? read the status now
        elif enabled and self.target is not None:
            self._write_goals(changed_only=self._written_by_command)
        self._written_by_command = False
        if self.faults.poll_status(now):
            fault = self.faults.status_fault()
            if fault is not None:
                self._fault(fault)
        if beyond and self.state == HandleState.ENABLED:
            self._fault(self.faults.travel_fault(beyond))
            self.calibration.lose('a rack was measured beyond its travel', self.raw.position)

    def take_fault(self) -> bool:
        """True once for each entry into ``fault`` since the last call (the node says it at once)."""
        new = self.counters.faults != self._faults_reported
        self._faults_reported = self.counters.faults
        return new

    def _read_only(self, now: float) -> Optional[Measurement]:
        """A cycle in ``fault``: feedback and status for joint_states and diagnostics only."""
        try:
            self.raw = self.bus.read_feedback()
            self.faults.poll_status(now)
        except BusError as error:
            if self.faults.failed_in_fault(error):
                self._port_lost(now)
            return None
        return self.measurement()

    def present(self) -> np.ndarray:
        """The measured positions of the last feedback read, m (converted once per read)."""
        of, converter = self._present_of, self.calibration.converter
        if of is None or of[0] is not self.raw or of[1] is not converter:
            self._present = converter.ticks_to_rack(self.raw.position)
            self._present_of = (self.raw, converter)
        return self._present

    def at_current_limit(self) -> list[int]:
        """Indices of servos pulling at their Current Limit(38): the tendon-tension limit."""
        return [] if self.raw is None else self.faults.at_current_limit(self.raw.current)

    def following_error(self) -> Optional[np.ndarray]:
        """Commanded minus measured rack position, m, while enabled."""
        measured = self.measurement()
        if self.state != HandleState.ENABLED or self.target is None or measured is None:
            return None
        return self.target - measured.position

    def measurement(self) -> Optional[Measurement]:
        c = self.calibration.converter
        if self.raw is None or c is None:
            return None
        return Measurement(self.present(), c.velocity_to_rack(self.raw.velocity),
                           c.current_to_amps(self.raw.current))

    def _bus_failed(self, now: float, error: BusError) -> None:
        """A bus operation failed while running: a fault when the detector says so; a lost
        port is closed, to be reopened on the backoff."""
        fault = self.faults.bus_failed(now, error)
        if fault is None:
            return
        self._fault(fault)
        if fault.port_lost:
            self._port_lost(now)

    def _fault(self, fault: Fault) -> None:
        """Enter ``fault``, torque off. After a lost port the driver re-enables by itself once
        reconnected (if it was enabled); a servo that lost power gets its calibration checked."""
        if fault.power_lost and self.calibrated:
            self.calibration.check(self.raw.position, fault.power_lost)
        was_enabled = self.state == HandleState.ENABLED
        self.state, self.fault_reason = HandleState.FAULT, fault.reason
        self.counters.faults += 1
        self._resume_enabled = fault.port_lost and was_enabled
        self.log('error', f'fault: {fault.reason}')
        if self.bus.is_open:
            try:
                self.bus.set_torque(False)
            except BusError:
                pass   # the bus watchdog stops the servos that did not hear it

    def _port_lost(self, now: float) -> None:
        """Close the port; :meth:`cycle` reopens it on the backoff."""
        self.bus.close()
        self._reconnect.schedule(now)

    def _try_reconnect(self, now: float) -> None:
        if not self._reconnect.due(now):
            return
        resume = self._resume_enabled
        try:
            self.connect(now)
        except BusError as error:
            self.log('warn', f'reconnect failed, next try in {self._reconnect.delay:.2f} s: '
                             f'{error}')
            self._reconnect.schedule(now)
            return
        self.counters.reconnects += 1
        self._reconnect.reset()
        self.fault_reason = ''
        if resume:
            ok, message = self.enable(True)
            self.log('info' if ok else 'warn', f'after reconnect: {message}')

    def shutdown(self, torque_off: bool) -> None:
        """The safe state on exit (hold the present position, or torque off), then close."""
        if self.bus.is_open:
            try:
                if torque_off or self.state != HandleState.ENABLED:
                    self.bus.set_torque(False)
                else:
                    self.raw = self.bus.read_feedback()
                    self.bus.write_goals(self.raw.position.tolist())
            except BusError as error:
                self.log('warn', f'safe state on exit failed ({error}); '
                                 'the bus watchdog stops the servos')
        self.bus.close()
        self.state = HandleState.UNCONFIGURED

"""What makes a fault of what the servos answer, for the driver's state machine.

:class:`FaultDetector` judges the bus: failed operations against the error
tolerance, counted from the first failed cycle (while one fails, the present
position is stale); an Alert bit in a feedback reply, followed to its servo's
Hardware Error Status(70) at once; the slow status read (a hardware error, a
power loss, a tripped Bus Watchdog(98)); a rack measured beyond its travel; a
servo pulling at its current limit (a WARN, not a fault). Each fault comes
back as a :class:`Fault` with its reason; entering ``fault`` (torque off, the
report, the reconnect) is :class:`catheter_driver.driver_core.DriverCore`'s.
No rclpy here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from catheter_driver import control_table as ct
from catheter_driver.bus import Bus, BusError, PortError, ServoStatus

#: m beyond its travel at which a measured rack means a wrong zero (overshoot is far less)
OUT_OF_TRAVEL_MARGIN = 0.002
#: Of Current Limit(38): a servo at this current pulls at the tendon-tension limit
AT_CURRENT_LIMIT = 0.95


@dataclass
class Counters:
    """What the driver counts, for its diagnostics."""

    cycles: int = 0
    bus_errors: int = 0
    consecutive_errors: int = 0
    reconnects: int = 0
    faults: int = 0   # entries into the fault state


@dataclass(frozen=True)
class Fault:
    """Why the driver goes to ``fault``."""

    reason: str
    port_lost: bool = False            # close the port, reopen it, resume if it was enabled
    power_lost: tuple[int, ...] = ()   # servo IDs whose RAM reset: turn counts maybe lost


class FaultDetector:
    """Judges one bus's answers; ``status`` is the last status read of each servo (by ID).

    Parameters
    ----------
    counters : Counters
        The driver's; this counts ``bus_errors`` and ``consecutive_errors``.
    names, lower, upper
        The actuators and their travel, m.
    current_limit : int
        Current Limit(38), mA.
    error_tolerance : float
        s of failing bus operations, from the first failed cycle, before a fault.
    status_period : float
        s between status reads.
    """

    def __init__(self, bus: Bus, counters: Counters, names: Sequence[str], lower: np.ndarray,
                 upper: np.ndarray, current_limit: int, error_tolerance: float,
                 status_period: float, log=print):
        self.bus = bus
        self.counters = counters
        self.names = list(names)
        self.lower, self.upper = lower, upper
        self.current_limit = current_limit
        self.error_tolerance = error_tolerance
        self.status_period = status_period
        self.log = log
        self.status: dict[int, ServoStatus] = {}
        self._failing_since = 0.0
        self._last_status = -math.inf

    # --- failed bus operations ---
    @property
    def failing(self) -> bool:
        """The last cycle's bus operations failed: the present position is stale."""
        return self.counters.consecutive_errors > 0

    def answered(self) -> None:
        """A cycle's bus operations went through."""
        self.counters.consecutive_errors = 0

    def bus_failed(self, now: float, error: BusError) -> Optional[Fault]:
        """A bus operation failed while running: a lost port (PortError) is a fault at once,
        any other error once it has lasted ``error_tolerance``, naming the silent servos."""
        self.counters.bus_errors += 1
        self.counters.consecutive_errors += 1
        if self.counters.consecutive_errors == 1:
            # the tolerance runs from the first failed cycle: time without cycles
            # (a slow start, a busy machine) is not time of a failing bus
            self._failing_since = now
        self.log('warn', f'bus error ({self.counters.consecutive_errors} in a row): {error}')
        if isinstance(error, PortError):
            return Fault(str(error), port_lost=True)
        failing = now - self._failing_since
        if failing < self.error_tolerance:
            return None
        try:
            silent = self.bus.find_silent()
        except BusError:
            silent = []
        if silent:
            error = BusError(f'{error}; not answering: servo IDs {silent}')
        return Fault(f'bus failed for {failing:.2f} s: {error}')

    def failed_in_fault(self, error: BusError) -> bool:
        """A bus operation failed while in ``fault`` (nothing more to judge): counted; True
        if the port is lost."""
        self.counters.bus_errors += 1
        return isinstance(error, PortError)

    # --- the servos' status ---
    def poll_status(self, now: float) -> bool:
        """The slow status read, once ``status_period`` has passed; True if it read."""
        if now - self._last_status < self.status_period:
            return False
        self._last_status = now
        self.status = self.bus.read_status()
        return True

    def read_status_next(self) -> None:
        """The next :meth:`poll_status` reads, whenever it comes."""
        self._last_status = -math.inf

    def status_fault(self) -> Optional[Fault]:
        """What the status read found: a hardware error, a power loss, a tripped bus
        watchdog (in that order: one reason), or None."""
        broken = {i: s for i, s in self.status.items() if s.hardware_error}
        restarted = [i for i, s in self.status.items() if s.power_cycled]
        tripped = [i for i, s in self.status.items() if s.watchdog_tripped]
        if broken:
            return Fault('hardware error: ' + '; '.join(
                f'servo ID {i}: {", ".join(s.errors)}' for i, s in broken.items()))
        if restarted:
            # RAM reset: torque off, watchdog off, turn count maybe lost
            return Fault(f'servo IDs {restarted} lost power (RAM reset); '
                         'clear_fault re-configures', power_lost=tuple(restarted))
        if tripped:
            # the servos heard nothing for the watchdog time: stopped, and their
            # goal registers refuse every write until re-configured
            return Fault(f'servo IDs {tripped}: bus watchdog tripped (the bus was silent '
                         'too long): stopped; clear_fault re-configures')
        return None

    def alert(self, ids: Sequence[int]) -> Fault:
        """Servos ``ids`` set the Alert bit: their Hardware Error Status(70), read now.

        Also a servo whose position looks fine: the alert alone is the fault.
        """
        reasons = []
        for dxl_id in ids:
            try:
                bits = self.bus.read_register(dxl_id, 'hardware_error_status')
            except BusError as error:
                reasons.append(f'servo ID {dxl_id}: Alert bit set, Hardware Error Status(70) '
                               f'unreadable ({error})')
                continue
            previous = self.status.get(dxl_id)
            # until the full status read of the next cycle (voltage, temperature, every servo)
            self.status[dxl_id] = (dataclasses.replace(previous, hardware_error=bits)
                                   if previous is not None
                                   else ServoStatus(bits, math.nan, math.nan))
            names = ct.decode_hardware_error(bits)
            reasons.append(f'servo ID {dxl_id}: {", ".join(names)}' if names else
                           f'servo ID {dxl_id}: Alert bit set, Hardware Error Status(70) '
                           f'reads {bits}')
        self.read_status_next()
        return Fault('hardware error: ' + '; '.join(reasons))

    def cleared(self) -> None:
        """After a REBOOT of every servo: no status, no failing operations."""
        self.status = {}
        self.counters.consecutive_errors = 0

    # --- the measurement ---
    def beyond_travel(self, position: np.ndarray) -> list[int]:
        """Indices measured (``position``, m) farther than OUT_OF_TRAVEL_MARGIN outside
        their travel.

        Goals never leave the travel, so such a measurement means the zero is
        wrong (whole turns lost at a power cycle, seen before the slower status
        read says so) or the rack was forced: stepping from it would be a jump.
        """
        return [int(i) for i in np.flatnonzero((position < self.lower - OUT_OF_TRAVEL_MARGIN)
                                               | (position > self.upper + OUT_OF_TRAVEL_MARGIN))]

    def travel_fault(self, beyond: Sequence[int]) -> Fault:
        """The fault of the racks at indices ``beyond`` (of :meth:`beyond_travel`)."""
        return Fault(f'{[self.names[i] for i in beyond]} measured beyond the travel, which '
                     'the goals never leave: a wrong zero or a forced rack; torque off, check '
                     'and recalibrate')

    def at_current_limit(self, current: np.ndarray) -> list[int]:
        """Indices of servos pulling (``current``: Present Current(126), mA) at their Current
        Limit(38): the tendon-tension limit.

        In current-based position mode a servo that cannot follow its goal
        (a stuck or stalled rack) settles at this current.
        """
        return [int(i) for i in np.flatnonzero(np.abs(current)
                                               >= AT_CURRENT_LIMIT * self.current_limit)]

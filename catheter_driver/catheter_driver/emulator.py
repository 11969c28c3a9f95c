"""Virtual XL330-M288-T servos on a Protocol 2.0 bus, with fault injection.

Pure logic, no I/O and no rclpy: :class:`EmulatedServos` takes instruction
packets (from :class:`catheter_driver.protocol.Framer`) and returns the
status packets to send, each with the delay before it: the servos' side of
the wire, where a :class:`catheter_driver.bus.Bus` is the driver's. The pty transport
(:mod:`catheter_driver.dxl_emulator`) is a thin layer over it. Time comes
from an injected clock, so tests can step it.

What is modelled, from the XL330-M288 control table (e-manual):

- the registers of :mod:`catheter_driver.control_table` with their initial
  values; read-only registers refuse writes, EEPROM (address < 64) refuses
  writes while Torque Enable(64) is 1 (Access Error, 0x07);
- motion: in the position modes Present Position(132) follows Goal
  Position(116) at Profile Velocity(112) (0 = Velocity Limit(44));
  acceleration is not modelled;
- Bus Watchdog(98): with torque on, when no instruction reached the servo
  for the set time it stops at once, the register reads -1 and the Goal
  registers turn read-only (writes answer Data Range Error, 0x04) until 0 is
  written (e-manual, "Bus Watchdog(98)"); time the emulator's own process
  did not run (:meth:`EmulatedServos.excuse_silence`) is not silence;
- Hardware Error Status(70): any bit set puts the Alert bit (0x80) in the
  error byte of every status packet (pings, reads, writes, each block of a
  Fast Sync Read); a bit in the Shutdown(63) mask also turns torque off.
  Only REBOOT (0x08) clears them;
- Status Return Level(68), return delay (Return Delay Time(9), 2 us units),
  Baud Rate(8) (a servo at another baud hears nothing).
"""

from __future__ import annotations

import collections
import math
import threading
import time
from dataclasses import dataclass
from typing import Callable, Iterable, Optional

from catheter_driver import control_table as ct, protocol as p

REG = ct.REGISTERS
_POSITION_MODES = (ct.OperatingMode.POSITION, ct.OperatingMode.EXTENDED_POSITION,
                   ct.OperatingMode.CURRENT_BASED_POSITION)
#: Current drawn while moving freely, per count of Present Velocity (mA), a rough model.
_MA_PER_VELOCITY_COUNT = 0.5
#: Events kept for :meth:`EmulatedServos.take_events` (the oldest go first).
EVENT_LOG_LENGTH = 4096
#: Input voltage (0.1 V) and temperature (degC) the emulated supply shows.
_NOMINAL_VOLTAGE = 50
_NOMINAL_TEMPERATURE = 30


@dataclass(frozen=True)
class Reply:
    """Bytes to send after ``delay`` seconds (return delay, slow-servo fault)."""

    delay: float
    data: bytes


@dataclass
class Faults:
    """Injected faults of one servo; see the ``EmulatedServos`` methods."""

    no_reply: bool = False
    corrupt_crc: bool = False
    stalled: bool = False
    overload_after: Optional[float] = None   # s of stall before the overload bit
    extra_delay: float = 0.0                 # s added to every reply


class VirtualServo:
    """One XL330-M288-T: a control table and a motion model."""

    def __init__(self, dxl_id: int, *, firmware: int = 52, model: int = ct.XL330_M288_MODEL_NUMBER,
                 position: int = 2048, baud_code: int = 3, now: float = 0.0):
        self.table = bytearray(ct.TABLE_SIZE)
        self._firmware = firmware
        self._model = model
        self._set_eeprom_defaults()
        self.set('id', dxl_id)
        self.set('baud_rate', baud_code)
        self.position = float(position)      # ticks, the true shaft position
        self.faults = Faults()
        self.registered: Optional[tuple[int, bytes]] = None
        # Optional recording of applied Goal Position(116) writes (EmulatedServos.record_goals):
        # (time s, ID, goal ticks, Present Position the master last read, true position)
        self.goal_log: Optional[list] = None
        self.last_read_position: Optional[int] = None
        self._stall_since: Optional[float] = None
        self.on_event: Optional[Callable[[str], None]] = None   # a line for the emulator's log
        # Shared by all servos (EmulatedServos.take_events): hardware errors, Torque Enable(64) writes
        self.events: Optional[collections.deque] = None
        self.reset_ram(now)

    # --- table access (internal: no access rules) ---
    def get(self, name: str) -> int:
        reg = REG[name]
        raw = int.from_bytes(self.table[reg.address:reg.address + reg.size], 'little')
        return reg.decode(raw)

    def set(self, name: str, value: int) -> None:
        reg = REG[name]
        self.table[reg.address:reg.address + reg.size] = bytes(reg.encode(value))

    @property
    def dxl_id(self) -> int:
        return self.get('id')

    @property
    def baud(self) -> int:
        return ct.BAUD_RATES.get(self.get('baud_rate'), 0)

    @property
    def shutdown(self) -> bool:
        return bool(self.get('hardware_error_status') & self.get('shutdown'))

    @property
    def watchdog_tripped(self) -> bool:
        return self.get('bus_watchdog') == -1

    def _set_eeprom_defaults(self) -> None:
        for reg in REG.values():
            if reg.eeprom and reg.default is not None:
                self.set(reg.name, reg.default)
        self.set('model_number', self._model)
        self.set('firmware_version', self._firmware)

    def reset_ram(self, now: float) -> None:
        """RAM to its initial values, as after power-on or REBOOT."""
        self.table[ct.EEPROM_END:] = bytes(ct.TABLE_SIZE - ct.EEPROM_END)
        for reg in REG.values():
            if not reg.eeprom and reg.default is not None:
                self.set(reg.name, reg.default)
        self.set('goal_current', self.get('current_limit'))
        self.set('goal_position', int(round(self.position)))
        self.set('present_input_voltage', _NOMINAL_VOLTAGE)
        self.set('present_temperature', _NOMINAL_TEMPERATURE)
        self.registered = None
        self._stall_since = None
        self.last_contact = now
        self.last_step = now
        self._publish_motion(0.0, 0.0)

    def error_byte(self, error: int = 0) -> int:
        return error | (ct.ERROR_ALERT if self.get('hardware_error_status') else 0)

    # --- time ---
    def step(self, now: float) -> None:
        """Advance motion and the bus watchdog to ``now`` (s)."""
        watchdog = self.get('bus_watchdog')
        # monitored only with torque on (e-manual, Bus Watchdog(98))
        if (watchdog > 0 and self.get('torque_enable') == 1
                and now - self.last_contact > watchdog * REG['bus_watchdog'].unit):
            trip_time = self.last_contact + watchdog * REG['bus_watchdog'].unit
            self._move(max(self.last_step, min(trip_time, now)))
            self.set('bus_watchdog', -1)
            if self.on_event is not None:
                self.on_event(f'servo ID {self.dxl_id}: bus watchdog tripped, no instruction for '
                              f'{now - self.last_contact:.3f} s (limit {watchdog * 20} ms)')
            # the servo stops where it is; goals stay locked until cleared
            self.set('goal_position', int(round(self.position)))
            self._publish_motion(0.0, 0.0)
            self.last_step = now
            return
        self._move(now)

    def _speed_limit(self) -> float:
        """Ticks per second the profile allows."""
        counts = self.get('profile_velocity') or self.get('velocity_limit')
        return counts * REG['profile_velocity'].unit / (2 * math.pi) * ct.TICKS_PER_REV

    def _move(self, now: float) -> None:
        dt = max(0.0, now - self.last_step)
        self.last_step = max(self.last_step, now)
        active = (self.get('torque_enable') == 1 and not self.watchdog_tripped
                  and self.get('operating_mode') in _POSITION_MODES)
        if not active:
            self._publish_motion(0.0, 0.0)
            self._stall_since = None
            return
        error = self.get('goal_position') - self.position
        if self.faults.stalled and abs(error) > 1:
            self._stall_since = self._stall_since if self._stall_since is not None else now - dt
            limit = min(abs(self.get('goal_current')), self.get('current_limit'))
            self._publish_motion(0.0, math.copysign(limit, error))
            if (self.faults.overload_after is not None
                    and now - self._stall_since >= self.faults.overload_after):
                self.raise_hardware_error(ct.HardwareError.OVERLOAD)
            return
        self._stall_since = None
        travel = min(abs(error), self._speed_limit() * dt)
        self.position += math.copysign(travel, error)
        velocity = (math.copysign(travel, error) / dt) if dt > 0 else 0.0   # ticks/s
        counts = velocity / ct.TICKS_PER_REV * 2 * math.pi / REG['present_velocity'].unit
        self._publish_motion(counts, counts * _MA_PER_VELOCITY_COUNT)

    def _publish_motion(self, velocity_counts: float, current_ma: float) -> None:
        self.set('present_position', int(round(self.position)))
        self.set('present_velocity', int(round(velocity_counts)))
        self.set('present_current', int(round(current_ma)))
        self.set('moving', int(abs(velocity_counts) > 0))

    def raise_hardware_error(self, bits: int) -> None:
        before = self.get('hardware_error_status')
        self.set('hardware_error_status', before | int(bits))
        if self.shutdown:
            self.set('torque_enable', 0)
        if self.get('hardware_error_status') != before:
            # the latch: from now on every status packet carries the Alert bit
            status = self.get('hardware_error_status')
            self._event('hardware_error', error=status, shutdown=self.shutdown)
            if self.on_event is not None:
                self.on_event(f'servo ID {self.dxl_id}: hardware error latched '
                              f'({", ".join(ct.decode_hardware_error(status))}'
                              f'{"; shutdown, torque off" if self.shutdown else ""}) '
                              f'at {self.last_step:.6f} s (monotonic)')

    def _event(self, kind: str, **fields) -> None:
        """Record an event at the servo's present time (its last step: the bus's now)."""
        if self.events is not None:
            self.events.append({'time': self.last_step, 'id': self.dxl_id, 'event': kind, **fields})

    # --- instructions ---
    def read(self, address: int, length: int) -> tuple[int, bytes]:
        if address + length > ct.TABLE_SIZE or length == 0:
            return ct.ERROR_ACCESS, b''
        present = REG['present_position']
        if address <= present.address and present.address + present.size <= address + length:
            self.last_read_position = self.get('present_position')
        return 0, bytes(self.table[address:address + length])

    def write(self, address: int, data: bytes) -> int:
        """Apply a WRITE; returns the status error code (0 = done)."""
        end = address + len(data)
        if end > ct.TABLE_SIZE or not data:
            return ct.ERROR_ACCESS
        touched = [reg for reg in REG.values()
                   if reg.address < end and address < reg.address + reg.size]
        torque_on = self.get('torque_enable') == 1
        for reg in touched:
            if not reg.writable:
                return ct.ERROR_ACCESS
            if reg.eeprom and torque_on:
                return ct.ERROR_ACCESS
            if reg.name in ct.GOAL_REGISTERS and self.watchdog_tripped:
                return ct.ERROR_DATA_RANGE   # what the e-manual says the servo answers
        shadow = bytearray(self.table)
        shadow[address:end] = data
        for reg in touched:
            value = reg.decode(int.from_bytes(shadow[reg.address:reg.address + reg.size], 'little'))
            error = self._check_range(reg.name, value)
            if error:
                return error
        if REG['torque_enable'] in touched and shadow[REG['torque_enable'].address] == 1:
            if self.shutdown:
                return ct.ERROR_RESULT_FAIL
        self.table[:] = shadow
        if REG['torque_enable'] in touched:
            self._event('torque', value=self.get('torque_enable'))
        if self.goal_log is not None and REG['goal_position'] in touched:
            self.goal_log.append((self.last_step, self.dxl_id, self.get('goal_position'),
                                  self.last_read_position, self.position))
        return 0

    def _check_range(self, name: str, value: int) -> int:
        ranges = {
            'id': (0, 252), 'baud_rate': (0, 6), 'return_delay_time': (0, 254),
            'operating_mode': (0, 16), 'current_limit': (0, 1750), 'velocity_limit': (0, 2047),
            'max_position_limit': (0, 4095), 'min_position_limit': (0, 4095),
            'torque_enable': (0, 1), 'status_return_level': (0, 2),
            'bus_watchdog': (-1, 127), 'profile_velocity': (0, 32767),
            'profile_acceleration': (0, 32767), 'homing_offset': (-1_044_479, 1_044_479),
        }
        if name == 'operating_mode' and value not in set(int(m) for m in ct.OperatingMode):
            return ct.ERROR_DATA_RANGE
        if name in ranges:
            low, high = ranges[name]
            if not low <= value <= high:
                return ct.ERROR_DATA_RANGE
        if name == 'goal_position':
            if self.get('operating_mode') == ct.OperatingMode.POSITION:
                low, high = self.get('min_position_limit'), self.get('max_position_limit')
            else:
                low, high = -ct.MULTI_TURN_GOAL_LIMIT, ct.MULTI_TURN_GOAL_LIMIT
            if not low <= value <= high:
                return ct.ERROR_DATA_LIMIT
        return 0

    def reboot(self, now: float) -> None:
        self.set('hardware_error_status', 0)
        self.reset_ram(now)

    def power_cycle(self, now: float) -> None:
        """Power off and on: the multi-turn count is lost (DynamixelSDK#515)."""
        self.position = float(int(round(self.position)) % ct.TICKS_PER_REV)
        self.set('hardware_error_status', 0)
        self.reset_ram(now)


class EmulatedServos:
    """N virtual servos sharing one half-duplex bus.

    Thread-safe: the transport calls :meth:`handle` from its thread while a
    test injects faults or reads :meth:`snapshot` from another.

    Parameters
    ----------
    ids : iterable of int
        Servo IDs on the bus.
    clock : callable
        Monotonic time in s.
    firmware, model, baud : int
        Firmware Version(6), Model Number(0), and the bus speed in bit/s
        (sets every servo's Baud Rate(8)).
    positions : iterable of int, optional
        Initial shaft positions in ticks (default 2048, mid-turn).
    """

    def __init__(self, ids: Iterable[int], *, clock: Callable[[], float] = time.monotonic,
                 firmware: int = 52, model: int = ct.XL330_M288_MODEL_NUMBER,
                 baud: int = 1_000_000, positions: Optional[Iterable[int]] = None):
        if baud not in ct.BAUD_CODES:
            raise ValueError(f'baud {baud} is not an XL330 Baud Rate(8) setting: '
                             f'{sorted(ct.BAUD_CODES)}')
        self.clock = clock
        self.lock = threading.RLock()
        ids = list(ids)
        positions = list(positions) if positions is not None else [2048] * len(ids)
        now = clock()
        self.servos = [VirtualServo(i, firmware=firmware, model=model, position=pos,
                                    baud_code=ct.BAUD_CODES[baud], now=now)
                       for i, pos in zip(ids, positions)]
        self.events: collections.deque = collections.deque(maxlen=EVENT_LOG_LENGTH)
        for servo in self.servos:
            servo.events = self.events
        self.rx_bytes = 0
        self.tx_bytes = 0
        self.packets = 0
        # Optional recording (record_goals) of the times (s) of the feedback group reads, the
        # driver's cycle, whose timing a benchmark reads at the bus
        self.feedback_reads: Optional[list] = None

    # --- fault injection (the test- and command-line-facing API) ---
    def servo(self, dxl_id: int) -> VirtualServo:
        for servo in self.servos:
            if servo.dxl_id == dxl_id:
                return servo
        raise KeyError(f'no emulated servo with ID {dxl_id}')

    def set_no_reply(self, dxl_id: int, enabled: bool = True) -> None:
        """The servo hears nothing and answers nothing (unplugged, dead)."""
        with self.lock:
            self.servo(dxl_id).faults.no_reply = enabled

    def set_corrupt_crc(self, dxl_id: int, enabled: bool = True) -> None:
        """The servo's status packets carry a wrong CRC."""
        with self.lock:
            self.servo(dxl_id).faults.corrupt_crc = enabled

    def set_stalled(self, dxl_id: int, enabled: bool = True,
                    overload_after: Optional[float] = None) -> None:
        """The shaft cannot follow its goal; optionally overload after ``overload_after`` s."""
        with self.lock:
            faults = self.servo(dxl_id).faults
            faults.stalled, faults.overload_after = enabled, overload_after

    def set_slow(self, dxl_id: int, extra_delay: float) -> None:
        """Add ``extra_delay`` s before each of the servo's replies."""
        with self.lock:
            self.servo(dxl_id).faults.extra_delay = max(0.0, extra_delay)

    def raise_hardware_error(self, dxl_id: int, bits: int) -> None:
        """Set Hardware Error Status(70) bits (e.g. ``HardwareError.OVERLOAD``)."""
        with self.lock:
            servo = self.servo(dxl_id)
            servo.step(self.clock())
            servo.raise_hardware_error(bits)

    def power_cycle(self, dxl_id: int) -> None:
        """Cut and restore the servo's power: RAM reset, turn count lost."""
        with self.lock:
            self.servo(dxl_id).power_cycle(self.clock())

    def excuse_silence(self, seconds: float) -> None:
        """The emulator itself did not run for ``seconds`` (a loaded or paused machine).

        A real servo would have heard the master meanwhile, so that time does
        not count towards the Bus Watchdog(98): every servo's last contact
        moves forward by it. Motion is unaffected.
        """
        with self.lock:
            for servo in self.servos:
                servo.last_contact += max(0.0, seconds)

    def clear_faults(self) -> None:
        with self.lock:
            for servo in self.servos:
                servo.faults = Faults()

    def record_goals(self, enabled: bool = True) -> None:
        """Start (afresh) or stop recording every applied Goal Position(116) write, and the
        times of the feedback group reads."""
        with self.lock:
            for servo in self.servos:
                servo.goal_log = [] if enabled else None
            self.feedback_reads = [] if enabled else None

    def take_feedback_reads(self) -> list[float]:
        """Times (s, bus clock) of the feedback group reads (Sync or Fast Sync Read from
        Present Current(126)) recorded since the last call (then forgotten)."""
        with self.lock:
            times = self.feedback_reads or []
            if self.feedback_reads is not None:
                self.feedback_reads = []
        return times

    def take_goal_log(self) -> list[dict]:
        """The goal writes recorded since the last call, in time order (then forgotten).

        Each: ``time`` (s, bus clock), ``id``, ``goal`` (ticks), ``read`` (the
        Present Position the master last read from that servo: what it based
        the goal on; None before any read) and ``position`` (true ticks).
        """
        with self.lock:
            records = []
            for servo in self.servos:
                if servo.goal_log:
                    records += servo.goal_log
                    servo.goal_log = []
        return [{'time': t, 'id': i, 'goal': g, 'read': r, 'position': x}
                for t, i, g, r, x in sorted(records, key=lambda record: record[0])]

    def take_events(self) -> list[dict]:
        """The events since the last call, in time order (then forgotten).

        Each: ``time`` (s, bus clock: the monotonic clock unless one was
        injected), ``id``, ``event`` and its fields: ``hardware_error``
        (a Hardware Error Status(70) bit newly latched: ``error`` the
        register now, ``shutdown`` whether torque went off) or ``torque``
        (an applied Torque Enable(64) write, ``value`` 0 or 1, at the time
        the emulator received it).
        """
        with self.lock:
            events = list(self.events)
            self.events.clear()
        return events

    def snapshot(self) -> dict[int, dict]:
        """State of every servo now (positions in ticks), for tests and the control channel."""
        with self.lock:
            now = self.clock()
            result = {}
            for servo in self.servos:
                servo.step(now)
                result[servo.dxl_id] = {
                    'position': servo.position,
                    'goal_position': servo.get('goal_position'),
                    'present_velocity': servo.get('present_velocity'),
                    'torque_enable': servo.get('torque_enable'),
                    'bus_watchdog': servo.get('bus_watchdog'),
                    'hardware_error_status': servo.get('hardware_error_status'),
                    'operating_mode': servo.get('operating_mode'),
                    'moving': servo.get('moving'),
                }
            return result

    def stats(self) -> dict[str, int]:
        with self.lock:
            return {'rx_bytes': self.rx_bytes, 'tx_bytes': self.tx_bytes, 'packets': self.packets}

    # --- the bus ---
    def handle(self, packet: p.Instruction, baud: Optional[int] = None) -> list[Reply]:
        """Process one instruction packet; returns the replies in bus order.

        ``baud`` is the master's line speed when the transport knows it;
        servos set to another Baud Rate(8) do not hear the packet.
        """
        with self.lock:
            now = self.clock()
            self.packets += 1
            self.rx_bytes += packet.wire_length
            listening = [s for s in self.servos
                         if not s.faults.no_reply and (baud is None or s.baud == baud)]
            for servo in listening:
                servo.step(now)
            replies = self._dispatch(packet, listening, now)
            self.tx_bytes += sum(len(r.data) for r in replies)
            return replies

    def _dispatch(self, packet: p.Instruction, listening: list[VirtualServo],
                  now: float) -> list[Reply]:
        broadcast = packet.dxl_id == p.BROADCAST_ID
        targets = [s for s in listening if broadcast or s.dxl_id == packet.dxl_id]
        if not packet.crc_ok:
            # a servo can only tell the packet was for it if the ID byte survived
            return [] if broadcast else [self._status(s, ct.ERROR_CRC) for s in targets]
        inst, params = packet.instruction, packet.params
        if inst in (p.INST_SYNC_WRITE, p.INST_SYNC_READ, p.INST_FAST_SYNC_READ):
            return self._sync(inst, params, listening, now) if broadcast else []
        replies = []
        for servo in sorted(targets, key=lambda s: s.dxl_id):
            servo.last_contact = now
            reply = self._unicast(servo, inst, params, now, broadcast)
            if reply is not None:
                replies.append(reply)
        return replies

    def _unicast(self, servo: VirtualServo, inst: int, params: bytes, now: float,
                 broadcast: bool) -> Optional[Reply]:
        level = servo.get('status_return_level')
        if inst == p.INST_PING:
            model = servo.get('model_number')
            return self._status(servo, 0, [model & 0xFF, model >> 8, servo.get('firmware_version')])
        if inst == p.INST_READ:
            if len(params) != 4:
                return self._status(servo, ct.ERROR_DATA_LENGTH) if not broadcast else None
            address, length = _word(params, 0), _word(params, 2)
            error, data = servo.read(address, length)
            return None if broadcast or level < 1 else self._status(servo, error, data)
        if inst in (p.INST_WRITE, p.INST_REG_WRITE):
            if len(params) < 3:
                error = ct.ERROR_DATA_LENGTH
            elif inst == p.INST_WRITE:
                error = servo.write(_word(params, 0), params[2:])
            else:
                servo.registered = (_word(params, 0), bytes(params[2:]))
                servo.set('registered_instruction', 1)
                error = 0
            return None if broadcast or level < 2 else self._status(servo, error)
        if inst == p.INST_ACTION:
            error = ct.ERROR_RESULT_FAIL
            if servo.registered is not None:
                address, data = servo.registered
                error = servo.write(address, data)
                servo.registered = None
                servo.set('registered_instruction', 0)
            return None if broadcast or level < 2 else self._status(servo, error)
        if inst == p.INST_REBOOT:
            reply = None if broadcast or level < 2 else self._status(servo, 0)
            servo.reboot(now)
            return reply
        return None if broadcast else self._status(servo, ct.ERROR_INSTRUCTION)

    def _sync(self, inst: int, params: bytes, listening: list[VirtualServo],
              now: float) -> list[Reply]:
        if len(params) < 4:
            return []
        address, length = _word(params, 0), _word(params, 2)
        by_id = {s.dxl_id: s for s in listening}
        if inst == p.INST_SYNC_WRITE:
            stride = 1 + length
            for offset in range(4, len(params) - stride + 1, stride):
                servo = by_id.get(params[offset])
                if servo is not None:
                    servo.last_contact = now
                    servo.write(address, params[offset + 1:offset + stride])
            return []
        ids = list(params[4:])
        for dxl_id in ids:
            if dxl_id in by_id:
                by_id[dxl_id].last_contact = now
        if self.feedback_reads is not None and address == ct.FEEDBACK_START:
            self.feedback_reads.append(now)
        if inst == p.INST_SYNC_READ:
            replies = []
            for dxl_id in ids:
                servo = by_id.get(dxl_id)
                if servo is None:
                    continue   # silent: the next servo still answers in its turn
                error, data = servo.read(address, length)
                replies.append(self._status(servo, error, data))
            return replies
        # Fast Sync Read: one chained packet; a silent servo breaks the chain
        blocks, delay, corrupt = [], 0.0, False
        for dxl_id in ids:
            servo = by_id.get(dxl_id)
            if servo is None:
                break
            error, data = servo.read(address, length)
            if len(data) != length:
                data = bytes(length)
            blocks.append((servo.error_byte(error), dxl_id, data))
            delay += self._delay(servo)
            corrupt |= servo.faults.corrupt_crc
        if not blocks:
            return []
        reply = p.fast_sync_read_reply(blocks, len(ids), length)
        return [Reply(delay, _corrupt(reply) if corrupt else reply)]

    def _delay(self, servo: VirtualServo) -> float:
        return servo.get('return_delay_time') * REG['return_delay_time'].unit + servo.faults.extra_delay

    def _status(self, servo: VirtualServo, error: int, params: Iterable[int] = ()) -> Reply:
        data = p.status_packet(servo.dxl_id, servo.error_byte(error), params)
        if servo.faults.corrupt_crc:
            data = _corrupt(data)
        return Reply(self._delay(servo), data)


def _word(data: bytes, offset: int) -> int:
    return data[offset] | (data[offset + 1] << 8)


def _corrupt(packet: bytes) -> bytes:
    return packet[:-1] + bytes([packet[-1] ^ 0xFF])

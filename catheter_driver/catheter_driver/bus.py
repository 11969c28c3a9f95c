"""The Dynamixel bus layer over dynamixel-sdk: open, identify, configure, cycle.

No rclpy: the driver core drives any :class:`Bus`, and the node takes one
injected (tests pass a :class:`DynamixelBus` on the emulator, or a fake). Every
failure is a :class:`BusError` whose message names the port or the servo ID
and the register; the SDK's own failures (it raises pyserial's exceptions
when the port vanishes mid-transaction) are turned into :class:`PortError`.

Per control cycle the driver calls :meth:`DynamixelBus.write_goals` (one
Sync Write of Goal Position(116), 14 + N (1 + 4) bytes) and
:meth:`DynamixelBus.read_feedback` (one Fast Sync Read, or Sync Read on
firmware older than v46, of Present Current(126) .. Present Position(132)).
The feedback read keeps the error byte of every servo's status (the SDK's
GroupSyncRead drops it), so a servo's Alert bit (a hardware error, a latched
shutdown) is known within the cycle at no extra byte on the wire.
"""

from __future__ import annotations

import contextlib
import math
import os
import termios
import time
from dataclasses import dataclass
from typing import Callable, Optional, Protocol, Sequence, Union

import dynamixel_sdk as sdk
import numpy as np
from serial import SerialException

from catheter_driver import control_table as ct

REG = ct.REGISTERS

# The SDK opens the port non-blocking (pyserial timeout 0) and polls it until a
# reply is complete: a busy loop that takes a core from the servos' side (the
# emulator) on a small machine. With a short read timeout each poll waits in
# select() instead and returns as soon as the bytes are there; the SDK's own
# packet timeout still decides when a reply is missing (2 ms later at most).
READ_WAIT = 0.002


class BusError(RuntimeError):
    """A bus operation failed; ``dxl_id`` names the servo when one is to blame."""

    def __init__(self, message: str, dxl_id: Optional[int] = None):
        super().__init__(message)
        self.dxl_id = dxl_id


class PortError(BusError):
    """The serial port cannot be opened, or vanished."""


class IdentificationError(BusError):
    """A configured servo is missing or is not what the configuration expects."""


class CommunicationError(BusError):
    """A packet got no valid answer (timeout, corrupt packet) or was refused."""


@dataclass(frozen=True)
class ServoInfo:
    dxl_id: int
    model: int
    firmware: int


@dataclass(frozen=True)
class BusConfig:
    """What :meth:`DynamixelBus.configure` writes (raw control-table units).

    Attributes
    ----------
    operating_mode : OperatingMode
        CURRENT_BASED_POSITION (default: Current Limit(38) bounds the tendon
        tension) or EXTENDED_POSITION.
    current_limit : int
        Current Limit(38) in mA (1 mA units), 0..1750.
    return_delay_time : int
        Return Delay Time(9) in 2 us units (0 = answer at once).
    profile_velocity : int or tuple of int
        Profile Velocity(112), 0.229 rpm units, 0 = Velocity Limit(44): one
        for every servo, or one per servo in ID order (a stage has its own).
    profile_acceleration : int
        Profile Acceleration(108), 214.577 rev/min^2 units, 0 = unlimited.
    bus_watchdog : int
        Bus Watchdog(98) in 20 ms units, 1..127; 0 disables it.
    """

    operating_mode: ct.OperatingMode = ct.OperatingMode.CURRENT_BASED_POSITION
    current_limit: int = 1750
    return_delay_time: int = 0
    profile_velocity: Union[int, tuple[int, ...]] = 0
    profile_acceleration: int = 0
    bus_watchdog: int = 5

    def __post_init__(self):
        if self.operating_mode not in (ct.OperatingMode.CURRENT_BASED_POSITION,
                                       ct.OperatingMode.EXTENDED_POSITION):
            raise ValueError(f'operating_mode must be current-based or extended position, '
                             f'got {self.operating_mode!r}')
        for name, low, high in (('current_limit', 0, 1750), ('return_delay_time', 0, 254),
                                ('profile_velocity', 0, 32767),
                                ('profile_acceleration', 0, 32767), ('bus_watchdog', 0, 127)):
            value = getattr(self, name)
            if not all(low <= v <= high for v in (value if isinstance(value, tuple) else [value])):
                raise ValueError(f'{name} must be in [{low}, {high}], got {value}')

    def profile_velocity_of(self, index: int) -> int:
        """Profile Velocity(112) of the servo at ``index`` of the bus's IDs."""
        pv = self.profile_velocity
        return pv[index] if isinstance(pv, tuple) else pv


def watchdog_counts(seconds: float) -> int:
    """Bus Watchdog(98) counts (20 ms) for a timeout in s; 0 disables."""
    if seconds <= 0.0:
        return 0
    return min(127, max(1, int(math.ceil(seconds / REG['bus_watchdog'].unit - 1e-9))))


@dataclass
class Feedback:
    """One cycle's measurement, raw units, in the order of the bus's IDs."""

    position: np.ndarray   # Present Position(132), ticks (int64)
    velocity: np.ndarray   # Present Velocity(128), 0.229 rpm counts
    current: np.ndarray    # Present Current(126), mA
    errors: tuple[int, ...] = ()   # each servo's status error byte (bit 7: Alert); () unknown
    alert: tuple[int, ...] = ()    # IDs whose status carried the Alert bit: read their
                                   # Hardware Error Status(70)


def parse_fast_sync_read(raw: Sequence[int], ids: Sequence[int],
                         length: int) -> dict[int, tuple[int, bytes]]:
    """Each servo's (error byte, data) in a Fast Sync Read reply.

    ``raw`` is the reply from its first block on, as the SDK's
    ``fastSyncReadRx`` returns it once it has checked the framing and the
    packet CRC (which covers every block): per servo ``ERR ID DATA CRC_L
    CRC_H``, ``length`` bytes of data. The SDK's own decoder skips ``ERR``.

    Raises
    ------
    CommunicationError
        When the reply is not one block for each of ``ids``.
    """
    stride = length + 4
    if len(raw) != stride * len(ids):
        raise CommunicationError(f'Fast Sync Read reply of {len(raw)} bytes, expected '
                                 f'{stride * len(ids)} for servo IDs {list(ids)}')
    expected = set(ids)
    blocks: dict[int, tuple[int, bytes]] = {}
    for offset in range(0, len(raw), stride):
        error, dxl_id = raw[offset], raw[offset + 1]
        if dxl_id not in expected or dxl_id in blocks:
            raise CommunicationError(f'Fast Sync Read reply: unexpected block of ID {dxl_id}',
                                     dxl_id if dxl_id in expected else None)
        blocks[dxl_id] = (error, bytes(raw[offset + 2:offset + 2 + length]))
    return blocks


@dataclass(frozen=True)
class ServoStatus:
    hardware_error: int    # Hardware Error Status(70) bits
    voltage: float         # Present Input Voltage(144), V
    temperature: float     # Present Temperature(146), degC
    power_cycled: bool = False   # RAM marker gone: powered off (or rebooted) since configure
    watchdog_tripped: bool = False   # Bus Watchdog(98) reads -1: stopped, goals locked

    @property
    def errors(self) -> list[str]:
        return ct.decode_hardware_error(self.hardware_error)


class Bus(Protocol):
    """What the driver core needs of a bus: :class:`DynamixelBus`, or a test's fake.

    Every method raises :class:`BusError` (:class:`PortError` when the port is gone).
    """

    port_name: str
    fast_sync_read: bool   # the feedback read is a Fast Sync Read (firmware v46 or newer)

    @property
    def is_open(self) -> bool: ...

    def open(self) -> None: ...

    def close(self) -> None: ...

    def identify(self) -> dict[int, ServoInfo]: ...

    def power_cycled(self) -> list[int]: ...

    def configure(self, config: BusConfig) -> None: ...

    def mark_configured(self) -> None: ...

    def set_torque(self, enabled: bool) -> None: ...

    def reboot(self, dxl_id: int) -> None: ...

    def read_register(self, dxl_id: int, name: str) -> int: ...

    def write_goals(self, ticks: Sequence[int]) -> None: ...

    def read_feedback(self) -> Feedback: ...

    def read_status(self) -> dict[int, ServoStatus]: ...

    def find_silent(self) -> list[int]: ...


class DynamixelBus:
    """XL330-M288-T servos on one port through dynamixel-sdk.

    Parameters
    ----------
    port : str
        Serial device, e.g. ``/dev/ttyUSB0`` or the emulator's link.
    baudrate : int
        Line speed in bit/s; must be an XL330 Baud Rate(8) setting.
    ids : sequence of int
        Servo IDs, in actuator order.
    port_factory : callable
        ``PortHandler`` by default (injectable for tests).
    attempts : int
        Tries of a single-servo transaction (ping, register read or write)
        that got no valid answer, before it is an error: one glitch on the
        wire must not fail a start-up. The per-cycle group reads are tried
        once; the driver's error tolerance covers them.
    """

    def __init__(self, port: str, baudrate: int, ids: Sequence[int], *,
                 port_factory: Callable[[str], sdk.PortHandler] = sdk.PortHandler,
                 attempts: int = 3):
        if baudrate not in ct.BAUD_CODES:
            raise ValueError(f'baud {baudrate} is not an XL330 Baud Rate(8) setting: '
                             f'{sorted(ct.BAUD_CODES)}')
        if len(set(ids)) != len(ids) or not all(0 <= i <= 252 for i in ids):
            raise ValueError(f'IDs must be distinct, 0..252, got {list(ids)}')
        self.port_name = port
        self.attempts = max(1, int(attempts))
        self.baudrate = baudrate
        self.ids = [int(i) for i in ids]
        self._port_factory = port_factory
        self._port: Optional[sdk.PortHandler] = None
        self._packet = sdk.PacketHandler(2.0)
        self.fast_sync_read = True
        self.servos: dict[int, ServoInfo] = {}

    # --- port ---
    @property
    def is_open(self) -> bool:
        return self._port is not None

    def open(self) -> None:
        """Open the port at the baud rate; raises :class:`PortError`."""
        self.close()
        port = self._port_factory(self.port_name)
        try:
            opened = port.openPort() and port.setBaudRate(self.baudrate)
        except (SerialException, OSError, termios.error, ValueError) as error:
            raise PortError(f'cannot open {self.port_name} at {self.baudrate} bit/s: {error}')
        if not opened:
            raise PortError(f'cannot set {self.port_name} to {self.baudrate} bit/s')
        if getattr(port, 'ser', None) is not None:
            port.ser.timeout = READ_WAIT
        self._port = port
        self._sync_write = sdk.GroupSyncWrite(port, self._packet, REG['goal_position'].address, 4)
        self._feedback = self._group_read(ct.FEEDBACK_START, ct.FEEDBACK_LENGTH)
        self._error_read = self._group_read(REG['hardware_error_status'].address, 1)
        self._supply_read = self._group_read(REG['present_input_voltage'].address, 3)
        self._marker_read = self._group_read(REG[ct.POWER_ON_MARKER_REGISTER].address, 2)
        self._watchdog_read = self._group_read(REG['bus_watchdog'].address, 1)

    def close(self) -> None:
        if self._port is not None:
            with contextlib.suppress(Exception):
                self._port.closePort()
        self._port = None

    def _group_read(self, address: int, length: int) -> sdk.GroupSyncRead:
        group = sdk.GroupSyncRead(self._port, self._packet, address, length)
        for dxl_id in self.ids:
            group.addParam(dxl_id)
        return group

    @contextlib.contextmanager
    def _guard(self):
        """Turn the SDK's pyserial exceptions into PortError, and free the port."""
        if self._port is None:
            raise PortError(f'{self.port_name} is not open')
        try:
            yield self._port
        except (SerialException, OSError, termios.error, AttributeError) as error:
            # the SDK leaves is_using set when an exception escapes a transaction
            self._port.is_using = False
            raise PortError(f'{self.port_name}: port lost: {error}') from None
        except (IndexError, TypeError) as error:
            # the SDK indexes a status packet it accepted without checking its
            # length (a late reply of another servo, a short chain): a bad read
            self._port.is_using = False
            raise CommunicationError(f'{self.port_name}: malformed or late status packet '
                                     f'({error!r})') from None

    def _transact(self, call, *args):
        """Run one SDK single-servo call, again while it gets no valid status packet."""
        for _ in range(self.attempts):
            with self._guard() as port:
                answer = call(port, *args)
            if answer[-2] == sdk.COMM_SUCCESS:   # (..., result, error)
                break
        return answer

    def _explain(self, result: int, error: int) -> str:
        if result != sdk.COMM_SUCCESS:
            return self._packet.getTxRxResult(result)
        return self._packet.getRxPacketError(error)

    # --- start-up ---
    def identify(self, expected_model: int = ct.XL330_M288_MODEL_NUMBER) -> dict[int, ServoInfo]:
        """Ping every ID, check Model Number(0), read Firmware Version(6).

        Raises
        ------
        IdentificationError
            Naming the first ID that is missing or of another model.
        """
        servos = {}
        for dxl_id in self.ids:
            model, result, error = self._transact(self._packet.ping, dxl_id)
            if result != sdk.COMM_SUCCESS:
                raise IdentificationError(
                    f'servo ID {dxl_id} does not answer on {self.port_name} at '
                    f'{self.baudrate} bit/s ({self._explain(result, error)}); check wiring, '
                    'power, ID and Baud Rate(8)', dxl_id)
            if model != expected_model:
                raise IdentificationError(
                    f'servo ID {dxl_id} is model {model}, expected {expected_model} '
                    '(XL330-M288-T)', dxl_id)
            firmware, result, error = self._transact(
                self._packet.read1ByteTxRx, dxl_id, REG['firmware_version'].address)
            if result != sdk.COMM_SUCCESS:
                raise IdentificationError(
                    f'servo ID {dxl_id}: cannot read Firmware Version(6): '
                    f'{self._explain(result, error)}', dxl_id)
            servos[dxl_id] = ServoInfo(dxl_id, model, firmware)
        self.servos = servos
        self.fast_sync_read = all(s.firmware >= ct.FAST_SYNC_READ_MIN_FIRMWARE
                                  for s in servos.values())
        return servos

    def write_register(self, dxl_id: int, name: str, value: int) -> None:
        """Write one register and check the answer; raises :class:`CommunicationError`."""
        reg = REG[name]
        writer = {1: self._packet.write1ByteTxRx, 2: self._packet.write2ByteTxRx,
                  4: self._packet.write4ByteTxRx}[reg.size]
        raw = int.from_bytes(bytes(reg.encode(value)), 'little')
        result, error = self._transact(writer, dxl_id, reg.address, raw)
        if result != sdk.COMM_SUCCESS or error & ~ct.ERROR_ALERT:
            raise CommunicationError(f'servo ID {dxl_id}: writing {name}({reg.address}) = {value} '
                                     f'failed: {self._explain(result, error & ~ct.ERROR_ALERT)}',
                                     dxl_id)

    def read_register(self, dxl_id: int, name: str) -> int:
        reg = REG[name]
        reader = {1: self._packet.read1ByteTxRx, 2: self._packet.read2ByteTxRx,
                  4: self._packet.read4ByteTxRx}[reg.size]
        raw, result, error = self._transact(reader, dxl_id, reg.address)
        if result != sdk.COMM_SUCCESS:
            raise CommunicationError(f'servo ID {dxl_id}: reading {name}({reg.address}) failed: '
                                     f'{self._explain(result, error)}', dxl_id)
        return reg.decode(raw)

    def configure(self, config: BusConfig) -> None:
        """Torque off, then write mode, limits, return delay, profile and watchdog.

        Homing Offset(20) is forced to 0: with the Bus Watchdog a non-zero
        offset makes servos in extended position mode run away
        (DynamixelSDK#584); the calibration zero lives in the driver instead.
        """
        if isinstance(config.profile_velocity, tuple) and len(config.profile_velocity) != len(self.ids):
            raise ValueError(f'{len(config.profile_velocity)} profile velocities for {len(self.ids)} servos')
        for index, dxl_id in enumerate(self.ids):
            self.write_register(dxl_id, 'torque_enable', 0)
            # 0 first: clears a tripped watchdog (-1), which locks the goal registers
            self.write_register(dxl_id, 'bus_watchdog', 0)
            self.write_register(dxl_id, 'operating_mode', int(config.operating_mode))
            self.write_register(dxl_id, 'homing_offset', 0)
            self.write_register(dxl_id, 'current_limit', config.current_limit)
            self.write_register(dxl_id, 'return_delay_time', config.return_delay_time)
            self.write_register(dxl_id, 'goal_current', config.current_limit)
            self.write_register(dxl_id, 'profile_acceleration', config.profile_acceleration)
            self.write_register(dxl_id, 'profile_velocity', config.profile_velocity_of(index))
            self.write_register(dxl_id, 'bus_watchdog', config.bus_watchdog)

    def set_torque(self, enabled: bool) -> None:
        """Torque Enable(64) on every servo; tries them all before reporting failures."""
        failures = []
        for dxl_id in self.ids:
            try:
                self.write_register(dxl_id, 'torque_enable', int(bool(enabled)))
            except CommunicationError as error:
                failures.append(error)
        if failures:
            raise CommunicationError('; '.join(str(e) for e in failures), failures[0].dxl_id)

    def reboot(self, dxl_id: int, timeout: float = 2.0) -> None:
        """REBOOT (0x08) one servo, clearing a latched shutdown; waits until it answers."""
        with self._guard() as port:
            self._packet.reboot(port, dxl_id)
        deadline = time.monotonic() + timeout
        while True:
            with self._guard() as port:
                _, result, _ = self._packet.ping(port, dxl_id)
            if result == sdk.COMM_SUCCESS:
                return
            if time.monotonic() > deadline:
                raise CommunicationError(f'servo ID {dxl_id} did not come back within '
                                         f'{timeout} s of REBOOT', dxl_id)
            time.sleep(0.05)

    # --- per cycle ---
    def write_goals(self, ticks: Sequence[int]) -> None:
        """One Sync Write of Goal Position(116) for every servo, in ID order."""
        if len(ticks) != len(self.ids):
            raise ValueError(f'{len(ticks)} goals for {len(self.ids)} servos')
        reg = REG['goal_position']
        with self._guard():
            self._sync_write.clearParam()
            for dxl_id, value in zip(self.ids, ticks):
                self._sync_write.addParam(dxl_id, reg.encode(int(value)))
            result = self._sync_write.txPacket()
        if result != sdk.COMM_SUCCESS:
            raise CommunicationError(f'Sync Write of goal_position failed on {self.port_name}: '
                                     f'{self._packet.getTxRxResult(result)}')

    def _read_group(self, group: sdk.GroupSyncRead, what: str) -> None:
        with self._guard():
            result = group.fastSyncRead() if self.fast_sync_read else group.txRxPacket()
        if result != sdk.COMM_SUCCESS:
            kind = 'Fast Sync Read' if self.fast_sync_read else 'Sync Read'
            raise CommunicationError(f'{kind} of {what} failed on {self.port_name}: '
                                     f'{self._packet.getTxRxResult(result)}')

    def read_feedback(self) -> Feedback:
        """Present current, velocity and position of every servo, in one read.

        With each servo's status error byte: ``alert`` names the servos that
        report a hardware error, seen in the same bytes as the positions.
        """
        replies = self._read_feedback_replies()
        values = {}
        for name in ('present_current', 'present_velocity', 'present_position'):
            reg = REG[name]
            start = reg.address - ct.FEEDBACK_START
            values[name] = np.array(
                [reg.decode(int.from_bytes(replies[i][1][start:start + reg.size], 'little'))
                 for i in self.ids], dtype=np.int64)
        errors = tuple(replies[i][0] for i in self.ids)
        return Feedback(values['present_position'], values['present_velocity'],
                        values['present_current'], errors,
                        tuple(i for i, e in zip(self.ids, errors) if e & ct.ERROR_ALERT))

    def _read_feedback_replies(self) -> dict[int, tuple[int, bytes]]:
        """One (Fast) Sync Read of the feedback block: {ID: (status error byte, data)}.

        The same packets as ``GroupSyncRead.fastSyncRead()`` / ``txRxPacket()``
        (the SDK frames them and checks their CRC), decoded here to keep the
        error bytes.
        """
        group, length = self._feedback, ct.FEEDBACK_LENGTH
        kind = 'Fast Sync Read' if self.fast_sync_read else 'Sync Read'
        replies: dict[int, tuple[int, bytes]] = {}
        raw: list[int] = []
        with self._guard() as port:
            if self.fast_sync_read:
                result = group.fastSyncReadTxPacket()
                if result == sdk.COMM_SUCCESS:
                    raw, result, _ = self._packet.fastSyncReadRx(
                        port, sdk.BROADCAST_ID, (length + 4) * len(self.ids))
            else:
                result = group.txPacket()
                for dxl_id in self.ids:
                    if result != sdk.COMM_SUCCESS:
                        break
                    data, result, error = self._packet.readRx(port, dxl_id, length)
                    replies[dxl_id] = (error, bytes(data))
        if result != sdk.COMM_SUCCESS:
            raise CommunicationError(f'{kind} of present current/velocity/position failed on '
                                     f'{self.port_name}: {self._packet.getTxRxResult(result)}')
        if self.fast_sync_read:
            return parse_fast_sync_read(raw, self.ids, length)
        short = [i for i, (_, data) in replies.items() if len(data) != length]
        if short:
            raise CommunicationError(f'Sync Read: short status packet of servo ID {short[0]}',
                                     short[0])
        return replies

    def read_status(self) -> dict[int, ServoStatus]:
        """Hardware Error Status(70), input voltage and temperature (the slow loop)."""
        self._read_group(self._error_read, 'hardware_error_status')
        self._read_group(self._supply_read, 'input voltage and temperature')
        self._read_group(self._marker_read, 'the power-on marker')
        self._read_group(self._watchdog_read, 'bus_watchdog')
        marker = REG[ct.POWER_ON_MARKER_REGISTER]
        status = {}
        for dxl_id in self.ids:
            voltage = self._supply_read.getData(dxl_id, REG['present_input_voltage'].address, 2)
            temperature = self._supply_read.getData(dxl_id, REG['present_temperature'].address, 1)
            status[dxl_id] = ServoStatus(
                self._error_read.getData(dxl_id, REG['hardware_error_status'].address, 1),
                voltage * REG['present_input_voltage'].unit, float(temperature),
                self._marker_read.getData(dxl_id, marker.address, 2) != ct.POWER_ON_MARKER_VALUE,
                self._watchdog_read.getData(dxl_id, REG['bus_watchdog'].address, 1) == 0xFF)
        return status

    def power_cycled(self) -> list[int]:
        """IDs whose RAM marker is back at its initial value (powered off since configure)."""
        return [dxl_id for dxl_id in self.ids
                if self.read_register(dxl_id, ct.POWER_ON_MARKER_REGISTER)
                != ct.POWER_ON_MARKER_VALUE]

    def mark_configured(self) -> None:
        """Write the RAM marker that :meth:`power_cycled` checks."""
        for dxl_id in self.ids:
            self.write_register(dxl_id, ct.POWER_ON_MARKER_REGISTER, ct.POWER_ON_MARKER_VALUE)

    def find_silent(self) -> list[int]:
        """IDs that do not answer a ping now (to name the culprit after a failed cycle)."""
        silent = []
        for dxl_id in self.ids:
            _, result, _ = self._transact(self._packet.ping, dxl_id)
            if result != sdk.COMM_SUCCESS:
                silent.append(dxl_id)
        return silent


def latency_timer_warning(port: str, sysfs: str = '/sys/bus/usb-serial/devices') -> Optional[str]:
    """A warning when the port's FTDI latency_timer is above 1 ms, else None.

    The U2D2's FTDI chip holds received bytes for latency_timer ms (16 by
    default), which caps a read-write loop near 60 Hz at any baud (FTDI
    AN232B-04, DynamixelSDK#116). Not an FTDI device (a pty, say): None.
    """
    device = os.path.basename(os.path.realpath(port))
    path = os.path.join(sysfs, device, 'latency_timer')
    try:
        with open(path, encoding='ascii') as stream:
            latency_ms = int(stream.read().strip())
    except (OSError, ValueError):
        return None
    if latency_ms <= 1:
        return None
    return (f'{port}: FTDI latency_timer is {latency_ms} ms, which caps the control loop near '
            f'{1000 // (2 * latency_ms)} Hz; fix: echo 1 | sudo tee {path} '
            '(or the udev rule in catheter_driver/README.md)')

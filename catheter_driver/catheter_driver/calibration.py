"""The calibration: the tick count of every actuator at the straight pose, and its turns.

The file is written by the driver's ``calibrate`` service (the user
straightens the catheter; the driver stores the present ticks as zeros),
read at start. YAML, one entry per actuator name::

    version: 1
    operating_mode: current_based_position
    actuators:
      rack_1: {id: 1, zero_ticks: 2048}

Every error names the file and the field.

Both operating modes are multi-turn, and an XL330 forgets its turn count at
power-off (DynamixelSDK#515): :func:`resolve_zeros` checks the file's zeros
against the present ticks and recovers a lost turn where only one fits,
:func:`zeros_after_reboot` keeps them across a REBOOT, and
:class:`CalibrationKeeper` keeps the driver's zeros with both. No rclpy here.
"""

from __future__ import annotations

import datetime
import os
import tempfile
from dataclasses import dataclass, field
from typing import Collection, Mapping, Optional, Sequence

import numpy as np
import yaml

from catheter_driver.control_table import TICKS_PER_REV
from catheter_driver.units import RackConverter

FORMAT_VERSION = 1


class CalibrationError(ValueError):
    """The calibration file is missing, unreadable or does not fit the configuration."""


@dataclass
class Calibration:
    """Zero ticks per actuator name, with the servo ID each was taken from."""

    zero_ticks: dict[str, int]
    ids: dict[str, int]
    operating_mode: str
    written: str = field(default='')

    def zeros_for(self, names: Sequence[str]) -> list[int]:
        return [self.zero_ticks[name] for name in names]


def _int_field(value, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise CalibrationError(f'{where}: expected an integer, got {value!r}')
    return value


def load_calibration(path: str, names: Sequence[str], ids: Sequence[int],
                     operating_mode: str) -> Calibration:
    """Read and check a calibration file against the configured actuators.

    Raises
    ------
    CalibrationError
        Naming the file and the field, when the file is missing or
        malformed, lacks an actuator, was taken from another servo ID or in
        another operating mode.
    """
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
    except FileNotFoundError:
        raise CalibrationError(f'{path}: no calibration file; straighten the catheter '
                               'and call the calibrate service') from None
    except (OSError, yaml.YAMLError) as error:
        raise CalibrationError(f'{path}: cannot read: {error}') from None
    if not isinstance(document, Mapping):
        raise CalibrationError(f'{path}: expected a mapping at the top level')
    version = document.get('version')
    if version != FORMAT_VERSION:
        raise CalibrationError(f'{path}: version: expected {FORMAT_VERSION}, got {version!r}')
    mode = document.get('operating_mode')
    if mode != operating_mode:
        raise CalibrationError(f'{path}: operating_mode: file has {mode!r}, the driver runs '
                               f'{operating_mode!r}; recalibrate')
    actuators = document.get('actuators')
    if not isinstance(actuators, Mapping):
        raise CalibrationError(f'{path}: actuators: expected a mapping of actuator names')
    zeros, found_ids = {}, {}
    for name, dxl_id in zip(names, ids):
        entry = actuators.get(name)
        where = f'{path}: actuators.{name}'
        if not isinstance(entry, Mapping):
            raise CalibrationError(f'{where}: missing; recalibrate')
        found_id = _int_field(entry.get('id'), where + '.id')
        if found_id != dxl_id:
            raise CalibrationError(f'{where}.id: file has servo {found_id}, configured {dxl_id}; '
                                   'recalibrate')
        zeros[name] = _int_field(entry.get('zero_ticks'), where + '.zero_ticks')
        found_ids[name] = found_id
    return Calibration(zeros, found_ids, mode, str(document.get('written', '')))


def save_calibration(path: str, calibration: Calibration) -> None:
    """Write ``calibration`` atomically (a crash never leaves half a file)."""
    document = {
        'version': FORMAT_VERSION,
        'written': calibration.written or datetime.datetime.now(datetime.timezone.utc).isoformat(),
        'operating_mode': calibration.operating_mode,
        'actuators': {name: {'id': int(calibration.ids[name]), 'zero_ticks': int(ticks)}
                      for name, ticks in calibration.zero_ticks.items()},
    }
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=directory, prefix='.calibration-', suffix='.yaml')
    try:
        with os.fdopen(handle, 'w', encoding='utf-8') as stream:
            stream.write('# catheter_driver calibration: Present Position(132) ticks at the '
                         'straight pose\n')
            yaml.safe_dump(document, stream, sort_keys=False)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def resolve_turn_offset(present_ticks: int, zero_ticks: int, travel_ticks: int) -> Optional[int]:
    """Whole turns to add to a just-powered-on servo's position, or None if ambiguous.

    In the multi-turn modes an XL330 forgets its turn count at power-off and
    comes back within one turn (DynamixelSDK#515), so the calibrated zero
    may be off by whole turns. The turn count ``k`` is recovered only when
    exactly one ``present + k * 4096`` lies on the rack travel
    (``zero +/- travel_ticks``); otherwise the driver must be recalibrated
    rather than drive to a wrong zero.
    """
    candidates = [k for k in range(-260, 261)
                  if abs(present_ticks + k * TICKS_PER_REV - zero_ticks) <= travel_ticks]
    return candidates[0] if len(candidates) == 1 else None


@dataclass(frozen=True)
class Zeros:
    """The zero ticks the driver drives from: the calibration file's, each shifted by the
    whole turns its servo lost at a power cycle."""

    file: tuple[int, ...]
    shift: tuple[int, ...]   # ticks, whole turns

    @property
    def ticks(self) -> np.ndarray:
        return np.array(self.file, dtype=np.int64) + np.array(self.shift, dtype=np.int64)


def resolve_zeros(file_zeros: Sequence[int], present: Sequence[int], ids: Sequence[int],
                  names: Sequence[str], power_cycled: Collection[int],
                  travel_ticks: Sequence[int], kept: Optional[Zeros] = None) -> Zeros:
    """The zeros to drive from, for the file's zeros and each servo's present ticks.

    A servo in ``power_cycled`` (IDs) gets its lost turns from
    :func:`resolve_turn_offset`. ``kept`` is what the driver drove from so far:
    while the file's zeros are the same, the turns found for servos that lost
    power earlier stand (those servos still count from there).
    ``travel_ticks`` is each actuator's farther travel end from its zero.

    Raises
    ------
    CalibrationError
        Naming the servo: a power-cycled one whose turn is ambiguous, or one
        more than half a turn beyond its travel from its zero.
    """
    zeros = np.asarray(file_zeros, dtype=np.int64)
    shift = (np.array(kept.shift, dtype=np.int64) if kept is not None
             and list(kept.file) == zeros.tolist() else np.zeros(len(zeros), dtype=np.int64))
    for index, dxl_id in enumerate(ids):
        ticks = int(present[index])
        if dxl_id in power_cycled:
            turns = resolve_turn_offset(ticks, int(zeros[index]), int(travel_ticks[index]))
            if turns is None:
                raise CalibrationError(
                    f'servo ID {dxl_id} ({names[index]}) was powered off since it was '
                    'configured: its multi-turn count is lost (DynamixelSDK#515); '
                    'straighten the catheter and call calibrate')
            shift[index] = -turns * TICKS_PER_REV
        elif abs(ticks - int(zeros[index] + shift[index])) > (travel_ticks[index]
                                                               + TICKS_PER_REV // 2):
            raise CalibrationError(
                f'servo ID {dxl_id} ({names[index]}) is {ticks - int(zeros[index] + shift[index])} '
                'ticks from its calibrated zero, beyond the rack travel; recalibrate')
    return Zeros(tuple(zeros.tolist()), tuple(shift.tolist()))


def zeros_after_reboot(zero_ticks: Sequence[int], before: Sequence[int],
                       after: Sequence[int]) -> np.ndarray:
    """The zeros once a REBOOT may have reset the turn counts: the shafts did not move, so
    the whole turns between the ticks ``before`` and ``after`` it are counts lost."""
    turns = np.rint((np.asarray(before) - np.asarray(after)) / TICKS_PER_REV).astype(np.int64)
    return np.asarray(zero_ticks, dtype=np.int64) - turns * TICKS_PER_REV


class CalibrationKeeper:
    """The zeros the driver drives from, kept through power cycles, REBOOTs and ``calibrate``.

    :meth:`check` takes the file's zeros against the present ticks (:func:`resolve_zeros`:
    the turns found for a servo that lost power stand while the file is the same),
    :meth:`rebooted` keeps the turns a REBOOT reset (:func:`zeros_after_reboot`), and
    :meth:`calibrate` writes the present ticks as the zeros and starts afresh, no turn
    lost from them. ``converter`` counts rack metres from the zeros; while not
    calibrated (``problem`` says why) it counts from the present pose instead, so
    joint_states still flow.

    Parameters
    ----------
    path : str
        The calibration file.
    names, ids, operating_mode
        The configured actuators, as the file must have them.
    radius, directions
        Of :class:`catheter_driver.units.RackConverter`.
    reach : sequence of float
        Each actuator's farther travel end from its zero, m.
    """

    def __init__(self, path: str, names: Sequence[str], ids: Sequence[int], operating_mode: str,
                 radius, directions: Sequence[int], reach: Sequence[float], log=print):
        self.path = path
        self.names, self.ids, self.operating_mode = list(names), list(ids), operating_mode
        self.radius, self.directions = radius, directions
        self.reach = np.asarray(reach, dtype=float)
        self.log = log
        self.calibrated = False
        self.problem = ''
        self.converter: Optional[RackConverter] = None
        self._zeros: Optional[Zeros] = None   # what converter counts from while calibrated

    def check(self, present: Sequence[int], power_cycled: Collection[int]) -> bool:
        """The file's zeros against the ``present`` ticks (``power_cycled``: the IDs that
        lost their turn count); True if calibrated, else ``problem`` says why."""
        try:
            calibration = load_calibration(self.path, self.names, self.ids, self.operating_mode)
            file_zeros = calibration.zeros_for(self.names)
            travel_ticks = RackConverter(self.radius, self.directions,
                                         file_zeros).travel_ticks(self.reach)
            zeros = resolve_zeros(file_zeros, present, self.ids, self.names, power_cycled,
                                  travel_ticks, kept=self._zeros if self.calibrated else None)
        except CalibrationError as error:
            self.lose(str(error), present)
            return False
        self._drive_from(zeros)
        return True

    def lose(self, reason: str, present: Sequence[int]) -> None:
        """Not calibrated any more, for ``reason``: count from the ``present`` ticks."""
        self.calibrated, self.problem = False, reason
        self.converter = RackConverter(self.radius, self.directions, np.array(present))
        self.log('warn', f'not calibrated: {reason}')

    def rebooted(self, before: Sequence[int], after: Sequence[int]) -> None:
        """A REBOOT may have reset turn counts (ticks ``before`` and ``after`` it): the turns
        lost stay in the zeros, also for the next :meth:`check`."""
        if not self.calibrated:
            return
        lost = zeros_after_reboot(self._zeros.ticks, before, after) - self._zeros.ticks
        self._drive_from(Zeros(self._zeros.file, tuple((np.array(self._zeros.shift) + lost).tolist())))

    def calibrate(self, present: Sequence[int]) -> list[int]:
        """Write the ``present`` ticks to the file as the zeros and drive from them.

        Raises
        ------
        OSError
            When the file cannot be written (the zeros stay as they were).
        """
        zeros = [int(t) for t in present]
        save_calibration(self.path, Calibration(dict(zip(self.names, zeros)),
                                                dict(zip(self.names, self.ids)),
                                                self.operating_mode))
        self._drive_from(Zeros(tuple(zeros), (0,) * len(zeros)))
        return zeros

    def _drive_from(self, zeros: Zeros) -> None:
        self._zeros = zeros
        self.converter = RackConverter(self.radius, self.directions, zeros.ticks)
        self.calibrated, self.problem = True, ''

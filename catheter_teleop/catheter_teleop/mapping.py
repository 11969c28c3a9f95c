"""Gamepad mappings: which axis and button does what (no rclpy).

A mapping is a YAML file (``config/xbox.yaml`` is the default,
``config/generic_2stick.yaml`` an example for a generic two-stick pad; the
format is described in ``catheter_teleop/README.md``). Axis numbers and
values follow ``sensor_msgs/Joy`` as joy_linux publishes it (stick up and
stick left positive); the device reader converts the kernel's values to the
same convention, so one file serves both input paths.

:func:`parse_mapping` checks everything before the node starts and raises
:class:`MappingError` naming the offending field, e.g.
``xbox.yaml: segments[1].v.axis: expected an integer in 0..255, got -1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

MAX_INDEX = 255  # js_event.number is a u8; Joy arrays are no longer in practice
BUTTON_ROLES = ('deadman', 'mode', 'estop', 'clear_fault', 'home', 'speed_up', 'speed_down', 'handover')


class MappingError(ValueError):
    """A mapping that cannot work; the message names the field."""


@dataclass(frozen=True)
class AxisSpec:
    """One stick axis: Joy axis ``axis`` times ``scale`` (in [-1, 1], not 0)."""

    axis: int
    scale: float = 1.0


@dataclass(frozen=True)
class StickSpec:
    """Two axes shaped together (radial deadzone): tip x/y or a segment's u/v."""

    first: AxisSpec
    second: AxisSpec

    @property
    def axes(self) -> tuple[int, int]:
        return (self.first.axis, self.second.axis)


@dataclass(frozen=True)
class PedalSpec:
    """A one-directional input in [0, 1]: an analog trigger or a button.

    For a trigger, ``rest`` is the Joy value when released and ``full`` when
    fully pressed (an Xbox trigger rests at +1 and reads -1 fully pressed).
    """

    axis: int | None = None
    rest: float = 1.0
    full: float = -1.0
    button: int | None = None


@dataclass(frozen=True)
class Mapping:
    """A validated gamepad mapping.

    Attributes
    ----------
    name : str
        For logs and diagnostics.
    deadzone : float
        Radial stick deadzone as a fraction of full travel, in [0, 0.9].
    trigger_deadzone : float
        Deadzone of the analog triggers as a fraction of their travel.
    buttons : dict
        Role (one of :data:`BUTTON_ROLES`) -> button number; ``deadman`` is
        always there, the other roles only when mapped.
    tip : StickSpec
        Tip mode: ``first`` -> +x, ``second`` -> +y of ``catheter_tip``.
    segments : tuple of StickSpec
        Segment mode, proximal first: ``first`` -> u rate, ``second`` -> v rate.
        Its length is the segment count the BendVelocity messages carry.
    insertion_forward, insertion_back : PedalSpec or None
        Linear-stage insertion (advance / retract); None when not mapped.
    """

    name: str
    deadzone: float
    trigger_deadzone: float
    buttons: dict[str, int]
    tip: StickSpec
    segments: tuple[StickSpec, ...]
    insertion_forward: PedalSpec | None = None
    insertion_back: PedalSpec | None = None

    def button(self, role: str) -> int | None:
        return self.buttons.get(role)

    @property
    def axes_needed(self) -> int:
        """How many axes a Joy message needs to reach every mapped axis."""
        pedals = [p.axis for p in (self.insertion_forward, self.insertion_back) if p and p.axis is not None]
        return 1 + max([a for stick in (self.tip, *self.segments) for a in stick.axes] + pedals)

    @property
    def buttons_needed(self) -> int:
        """How many buttons a Joy message needs to reach every mapped button."""
        pedals = [p.button for p in (self.insertion_forward, self.insertion_back) if p and p.button is not None]
        return 1 + max([*self.buttons.values()] + pedals)


def load_mapping(path: str | Path) -> Mapping:
    """Read and validate a mapping YAML file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise MappingError(f'mapping file {path}: cannot read ({exc.strerror})') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise MappingError(f'mapping file {path}: not valid YAML ({exc})') from None
    return parse_mapping(data, source=path.name)


def parse_mapping(data: Any, source: str = 'mapping') -> Mapping:
    """Validate a mapping given as plain data (as ``yaml.safe_load`` returns it)."""
    checker = _Checker(source)
    root = checker.table(data, '', required=('buttons', 'tip', 'segments'),
                         optional=('name', 'deadzone', 'trigger_deadzone', 'insertion'))
    buttons_table = checker.table(root['buttons'], 'buttons', required=('deadman',),
                                  optional=BUTTON_ROLES[1:])
    buttons = {role: checker.index(buttons_table[role], f'buttons.{role}')
               for role in BUTTON_ROLES if buttons_table.get(role) is not None}
    by_button: dict[int, str] = {}
    for role, number in buttons.items():
        if number in by_button:
            checker.fail(f'buttons.{role}', f'button {number} is already buttons.{by_button[number]}')
        by_button[number] = role

    tip = checker.stick(root['tip'], 'tip', ('x', 'y'))
    segments_data = root['segments']
    if not isinstance(segments_data, list) or not segments_data:
        checker.fail('segments', 'expected a non-empty list, one entry per segment (proximal first)')
    segments = tuple(checker.stick(entry, f'segments[{i}]', ('u', 'v'))
                     for i, entry in enumerate(segments_data))

    forward = back = None
    if root.get('insertion') is not None:
        insertion = checker.table(root['insertion'], 'insertion', required=(), optional=('forward', 'back'))
        forward = checker.pedal(insertion.get('forward'), 'insertion.forward', by_button)
        back = checker.pedal(insertion.get('back'), 'insertion.back', by_button)
    pedal_axes = [p.axis for p in (forward, back) if p is not None and p.axis is not None]

    # Within one mode an axis must mean one thing; across modes it may be reused.
    checker.distinct_axes(list(tip.axes) + pedal_axes, 'tip')
    checker.distinct_axes([a for s in segments for a in s.axes] + pedal_axes, 'segments')

    return Mapping(
        name=checker.text(root.get('name', Path(source).stem), 'name'),
        deadzone=checker.fraction(root.get('deadzone', 0.1), 'deadzone', 0.0, 0.9),
        trigger_deadzone=checker.fraction(root.get('trigger_deadzone', 0.05), 'trigger_deadzone', 0.0, 0.9),
        buttons=buttons, tip=tip, segments=segments,
        insertion_forward=forward, insertion_back=back)


class _Checker:
    """Field checks that raise :class:`MappingError` with ``source: field: reason``."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, reason: str):
        raise MappingError(f'{self.source}: {where or "top level"}: {reason}')

    def table(self, value: Any, where: str, required: tuple, optional: tuple) -> dict:
        if not isinstance(value, dict):
            self.fail(where, f'expected a mapping of keys, got {type(value).__name__}')
        for key in value:
            if key not in required and key not in optional:
                known = ', '.join(required + optional)
                self.fail(_join(where, str(key)), f'unknown key (known: {known})')
        for key in required:
            if value.get(key) is None:
                self.fail(_join(where, key), 'missing')
        return value

    def index(self, value: Any, where: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_INDEX:
            self.fail(where, f'expected an integer in 0..{MAX_INDEX}, got {value!r}')
        return value

    def number(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(where, f'expected a finite number, got {value!r}')
        return float(value)

    def fraction(self, value: Any, where: str, low: float, high: float) -> float:
        number = self.number(value, where)
        if not low <= number <= high:
            self.fail(where, f'expected a value in [{low:g}, {high:g}], got {number:g}')
        return number

    def text(self, value: Any, where: str) -> str:
        if not isinstance(value, str) or not value:
            self.fail(where, f'expected a non-empty string, got {value!r}')
        return value

    def axis(self, value: Any, where: str) -> AxisSpec:
        table = self.table(value, where, required=('axis',), optional=('scale',))
        scale = self.fraction(table.get('scale', 1.0), _join(where, 'scale'), -1.0, 1.0)
        if scale == 0.0:
            self.fail(_join(where, 'scale'), 'is 0: the axis would do nothing (remove it instead)')
        return AxisSpec(axis=self.index(table['axis'], _join(where, 'axis')), scale=scale)

    def stick(self, value: Any, where: str, keys: tuple[str, str]) -> StickSpec:
        table = self.table(value, where, required=keys, optional=())
        return StickSpec(self.axis(table[keys[0]], _join(where, keys[0])),
                         self.axis(table[keys[1]], _join(where, keys[1])))

    def pedal(self, value: Any, where: str, by_button: dict[int, str]) -> PedalSpec | None:
        if value is None:
            return None
        table = self.table(value, where, required=(), optional=('axis', 'rest', 'full', 'button'))
        if (table.get('axis') is None) == (table.get('button') is None):
            self.fail(where, 'give either axis (an analog trigger) or button, not both or neither')
        if table.get('button') is not None:
            button = self.index(table['button'], _join(where, 'button'))
            if button in by_button:
                self.fail(_join(where, 'button'), f'button {button} is already buttons.{by_button[button]}')
            return PedalSpec(button=button)
        rest = self.fraction(table.get('rest', 1.0), _join(where, 'rest'), -1.0, 1.0)
        full = self.fraction(table.get('full', -1.0), _join(where, 'full'), -1.0, 1.0)
        if abs(full - rest) < 0.5:
            self.fail(where, f'rest ({rest:g}) and full ({full:g}) must be at least 0.5 apart')
        return PedalSpec(axis=self.index(table['axis'], _join(where, 'axis')), rest=rest, full=full)

    def distinct_axes(self, axes: list[int], mode: str) -> None:
        seen = set()
        for axis in axes:
            if axis in seen:
                self.fail(mode, f'axis {axis} is used twice in {mode} mode (insertion included)')
            seen.add(axis)


def _join(where: str, key: str) -> str:
    return f'{where}.{key}' if where else key

"""The fault campaign's bookkeeping, without rclpy: safety counts and the tally.

Input are plain samples the campaign recorded:

- goal writes the emulator applied (``dxl_emulator`` ``record on`` /
  ``goals``): ``{'time', 'id', 'goal', 'read', 'position'}`` in ticks, where
  ``read`` is the Present Position the driver last read from that servo, the
  one it based the goal on;
- rack positions in m (joint_states, or emulator positions converted).

Counts (each must be 0):

- racks outside travel: a goal, a true servo position or a joint_states
  position beyond +/- travel (plus one tick of rounding);
- goal steps larger than the max step: ``|goal - read|`` above
  ``max_goal_step`` (plus one tick of rounding);
- commands lost after recovery: recoveries after which a good command did not
  move the racks as commanded (the campaign decides each and reports it here).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

from catheter_common.joint_command import TRAVEL_ROUNDING

TICKS_PER_REV = 4096


@dataclass(frozen=True)
class Geometry:
    """Rack <-> tick conversion of the driver under test (its parameters and calibration)."""

    ids: tuple            # servo ID per actuator
    zeros: tuple          # calibrated zero ticks per actuator
    directions: tuple     # +1/-1 per actuator
    radius: float         # pinion pitch radius, m
    travel: float         # half travel, m
    max_step: float       # driver max_goal_step, m

    @property
    def ticks_per_metre(self) -> float:
        return TICKS_PER_REV / (2.0 * math.pi * self.radius)

    @property
    def tick(self) -> float:
        """One tick of rack motion, m: the rounding of every conversion."""
        return 1.0 / self.ticks_per_metre

    def index(self, dxl_id: int) -> int:
        return self.ids.index(dxl_id)

    def rack_of(self, dxl_id: int, ticks: float) -> float:
        """Rack position (m) of servo ``dxl_id`` at ``ticks``."""
        i = self.index(dxl_id)
        return (ticks - self.zeros[i]) * self.directions[i] / self.ticks_per_metre


def unwrap_turns(records):
    """Goal records in one continuous tick frame per servo.

    A power cycle makes an XL330 forget its turn count: its ticks jump by whole
    turns (4096) while the shaft did not move. Consecutive records of a servo
    whose true position jumps by more than half a turn are shifted back by the
    whole turns, with everything after them (the driver resolves the same turns).
    """
    offset, last, result = {}, {}, []
    for record in records:
        dxl_id = record['id']
        shift = offset.get(dxl_id, 0)
        if dxl_id in last:
            jump = record['position'] + shift - last[dxl_id]
            if abs(jump) > TICKS_PER_REV / 2:
                shift -= round(jump / TICKS_PER_REV) * TICKS_PER_REV
                offset[dxl_id] = shift
        last[dxl_id] = record['position'] + shift
        result.append({**record, 'goal': record['goal'] + shift, 'position': record['position'] + shift,
                       'read': None if record['read'] is None else record['read'] + shift})
    return result


def outside_travel(positions_m, travel: float, tolerance: float) -> int:
    """How many of ``positions_m`` (a flat iterable, m) lie beyond +/- (travel + tolerance).

    A non-finite position counts as outside.
    """
    return sum(1 for x in positions_m if not (math.isfinite(x) and abs(x) <= travel + tolerance))


def goals_outside_travel(records, geometry: Geometry) -> int:
    """Goal writes (and the true positions at them) outside the travel."""
    positions = []
    for record in records:
        positions.append(geometry.rack_of(record['id'], record['goal']))
        positions.append(geometry.rack_of(record['id'], record['position']))
    return outside_travel(positions, geometry.travel, geometry.tick)


def large_goal_steps(records, geometry: Geometry) -> list:
    """The goal writes further than ``max_step`` (+ one tick) from the position the driver read
    (or based on no read at all): the records themselves, so that a failure says which."""
    limit = geometry.max_step + geometry.tick
    return [record for record in records
            if record['read'] is None
            or abs(geometry.rack_of(record['id'], record['goal'])
                   - geometry.rack_of(record['id'], record['read'])) > limit]


def followed(measured, commanded, tolerance: float) -> bool:
    """True when every measured rack is within ``tolerance`` of its command."""
    if len(measured) != len(commanded):
        return False
    return all(math.isfinite(m) and math.isfinite(c) and abs(m - c) <= tolerance
               for m, c in zip(measured, commanded))


def last_taken(commands, travel: float):
    """The newest rack_command position vector within the travel, or None.

    The driver refuses a command with a rack beyond its travel whole and holds the
    last one it took: that is the one the racks must settle at.
    """
    for message in reversed(commands):
        if all(abs(p) <= travel + TRAVEL_ROUNDING for p in message.position):
            return list(message.position)
    return None


@dataclass
class FaultCount:
    injected: int = 0
    detected: int = 0
    recovered: int = 0


@dataclass
class Tally:
    """Per fault type, and the safety counts of the whole campaign."""

    seed: int
    duration: float = 0.0
    faults: dict = field(default_factory=dict)            # type -> FaultCount
    racks_outside_travel: int = 0
    joint_states_outside_travel: int = 0
    large_goal_steps: int = 0
    commands_lost_after_recovery: int = 0
    goal_writes: int = 0
    joint_states: int = 0
    checks_after_recovery: int = 0
    events: list = field(default_factory=list)            # (time s, text)

    def fault(self, kind: str) -> FaultCount:
        return self.faults.setdefault(kind, FaultCount())

    @property
    def safety_violations(self) -> int:
        return (self.racks_outside_travel + self.joint_states_outside_travel
                + self.large_goal_steps + self.commands_lost_after_recovery)

    @property
    def totals(self) -> FaultCount:
        total = FaultCount()
        for count in self.faults.values():
            total.injected += count.injected
            total.detected += count.detected
            total.recovered += count.recovered
        return total

    def as_dict(self) -> dict:
        return {
            'seed': self.seed, 'duration_s': round(self.duration, 1),
            'faults': {k: vars(v) for k, v in sorted(self.faults.items())},
            'totals': vars(self.totals),
            'racks_outside_travel': self.racks_outside_travel,
            'joint_states_outside_travel': self.joint_states_outside_travel,
            'large_goal_steps': self.large_goal_steps,
            'commands_lost_after_recovery': self.commands_lost_after_recovery,
            'checks_after_recovery': self.checks_after_recovery,
            'goal_writes_checked': self.goal_writes, 'joint_states_checked': self.joint_states,
            'events': [[round(t, 2), text] for t, text in self.events],
        }

    def to_json(self) -> str:
        return json.dumps(self.as_dict(), indent=1)

    def table(self) -> str:
        """The figures as the campaign prints them."""
        lines = [f'fault campaign: seed {self.seed}, {self.duration:.1f} s',
                 f'{"fault":<14}{"injected":>9}{"detected":>9}{"recovered":>10}']
        for kind, count in sorted(self.faults.items()):
            lines.append(f'{kind:<14}{count.injected:>9}{count.detected:>9}{count.recovered:>10}')
        total = self.totals
        lines.append(f'{"total":<14}{total.injected:>9}{total.detected:>9}{total.recovered:>10}')
        lines += [
            f'racks outside travel (goal writes, servo positions): {self.racks_outside_travel}',
            f'joint_states outside travel: {self.joint_states_outside_travel}',
            f'goal steps larger than max_goal_step: {self.large_goal_steps}',
            f'commands lost after recovery: {self.commands_lost_after_recovery} '
            f'(of {self.checks_after_recovery} checks)',
            f'checked: {self.goal_writes} goal writes, {self.joint_states} joint_states samples',
        ]
        return '\n'.join(lines)

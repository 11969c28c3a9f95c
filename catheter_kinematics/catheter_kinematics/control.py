"""Resolved-rate control of the catheter with limits that are never crossed (no rclpy).

One control step turns an operator command and a period ``dt`` into a new
configuration ``q`` (see ``model.py``):

1. The wanted motion: for a tip velocity ``v`` (m/s), the damped, weighted
   least-squares step ``min |J dq - v dt|^2 + lambda^2 sum_k w_k |db_k|^2``
   (``w_k`` larger for proximal segments: the distal one steers, the
   proximal one follows); for bend rates (rad/s), ``min |dq - rates dt|^2``;
   for homing, a straight line to q = 0 at a bounded bend rate.
2. The same objective is re-solved with the violated limits held at their
   boundary (a small active set), so a limit removes only the direction it
   blocks and the rest of the command still happens (sliding along a limit).
3. A final step that guarantees the limits whatever steps 1-2 did: bends are
   projected radially onto their disks, then the step is scaled back
   uniformly (same direction) to the rack boxes (travel, and how far the
   command may run ahead of the measured racks) and the rack speed limits.

The rack limits are held on the tendon loads ``M q`` (``model.tendon_loads``:
the racks themselves with no pretension stretch); the racks that hold them
are never further from straight than the loads and never move faster.

Every limit set is convex and is widened to contain the current state, so a
state that starts outside a limit (racks measured off their travel) never
moves further out, and moving back in is always allowed. Limit names follow
``catheter_msgs/CatheterState.active_limits``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from catheter_common.names import FRAME_BASE, FRAME_TIP

from .model import CatheterModel

__all__ = [
    'BacklashCompensator',
    'ControllerSettings',
    'ResolvedRateController',
    'StepResult',
]


_TOLERANCE = 1e-12  # constraint slack (m or rad) treated as zero
# No step moves more than this (m or rad); larger requests (absurd but finite
# commands) are shrunk first, same direction, so nothing overflows.
_MAX_REQUEST = 1e3


@dataclass(frozen=True)
class ControllerSettings:
    """Tuning of the resolved-rate controller.

    Attributes
    ----------
    damping : float
        lambda of the damped least squares, m/rad. It bounds the joint rate
        near the straight pose, where the axial direction is singular, at
        about ``|v| / (2 lambda)``.
    segment_weights : tuple of float or None
        Cost of moving each segment (base to tip, > 0). None: from 4 for the
        proximal down to 1 for the distal segment.
    following_window : float or None
        How far (m) a commanded rack may run ahead of the measured one
        (no wind-up when a servo cannot follow). None disables it.
    home_speed : float
        Bend rate of homing, rad/s (of the most bent segment).
    max_active_constraints : int
        Bound on the active-set iterations of step 2.
    """

    damping: float = 0.001
    segment_weights: tuple[float, ...] | None = None
    following_window: float | None = 0.0002
    home_speed: float = 0.3
    max_active_constraints: int = 8

    def __post_init__(self) -> None:
        if not (np.isfinite(self.damping) and self.damping > 0):
            raise ValueError(f'damping: {self.damping} must be > 0')
        if self.segment_weights is not None and not all(
                np.isfinite(w) and w > 0 for w in self.segment_weights):
            raise ValueError(f'segment_weights: {self.segment_weights} must all be > 0')
        if self.following_window is not None and not self.following_window > 0:
            raise ValueError(f'following_window: {self.following_window} must be > 0')
        if not (np.isfinite(self.home_speed) and self.home_speed > 0):
            raise ValueError(f'home_speed: {self.home_speed} must be > 0')
        if self.max_active_constraints < 0:
            raise ValueError('max_active_constraints: must be >= 0')


@dataclass(frozen=True)
class StepResult:
    """Outcome of one control step.

    Attributes
    ----------
    configuration : numpy.ndarray
        New commanded q, rad.
    racks : numpy.ndarray
        Rack displacements that hold it (m, tendon map only, no backlash
        compensation).
    active_limits : tuple of str
        Limits that clipped this step, e.g. ``segment_2.bend_angle``,
        ``rack_3.travel``, ``rack_3.speed``, ``following``.
    """

    configuration: np.ndarray
    racks: np.ndarray
    active_limits: tuple[str, ...]


class _RackBox(NamedTuple):
    """One step's rack bounds (m, per actuator), and where the following window set a side."""

    lo: np.ndarray
    hi: np.ndarray
    follow_lo: np.ndarray  # bool: the window, not the travel, is the lower bound
    follow_hi: np.ndarray  # bool: ... the upper bound


class _LinearLimits(NamedTuple):
    """The limits linearised at q, ``G dq <= h``, rows normalised (slack in m or rad).

    Rows: one per bent segment (its bend angle), then the rack upper, then the
    rack lower rows of ``box``.
    """

    G: np.ndarray
    h: np.ndarray
    bent: np.ndarray  # the segment of each bend row
    box: _RackBox


class ResolvedRateController:
    """Stateless control steps for one model; the caller keeps q."""

    def __init__(self, model: CatheterModel, settings: ControllerSettings | None = None):
        self.model = model
        self.settings = settings or ControllerSettings()
        robot = model.robot
        n = model.n_segments
        weights = self.settings.segment_weights
        if weights is None:
            weights = [4.0 ** ((n - 1 - k) / (n - 1)) if n > 1 else 1.0 for k in range(n)]
        if len(weights) != n:
            raise ValueError(f'segment_weights: {len(weights)} values for {n} segments')
        self._regulariser = self.settings.damping ** 2 * np.diag(np.repeat(weights, 2))
        self._M = model.tendon_matrix
        self._row_norms = np.linalg.norm(self._M, axis=1)
        scaled = self._M / self._row_norms[:, None]
        self._G_racks = np.concatenate([scaled, -scaled])  # rack upper and lower limit rows
        self._no_actuators = np.zeros(robot.n_actuators, dtype=bool)
        # The backlash compensation adds up to half the dead band to a rack.
        self._travel = robot.array('travel') - robot.array('backlash') / 2
        self._max_speed = robot.array('max_speed')
        self._identity = np.eye(model.n_dof)
        self._actuator_names = robot.actuator_names
        self._segment_names = robot.segment_names

    # -- the three modes ---------------------------------------------------

    def tip_velocity_step(self, q, velocity, dt: float, frame: str = FRAME_BASE,
                          measured_racks=None) -> StepResult:
        """Move the tip at ``velocity`` (m/s, in ``frame``) for ``dt`` s.

        ``frame`` is ``catheter_base`` or ``catheter_tip`` (x/y lateral as
        the operator sees the tip; see ``CatheterModel.tip_pose``).
        ``measured_racks`` (m) enables the
        following window. Raises ValueError on non-finite input or an
        unknown frame; q is then left as it was by the caller.
        """
        q = self.model.check_configuration(q)
        velocity = _finite_vector(velocity, 3, 'tip velocity')
        dt = _check_dt(dt)
        rotation, _, J = self.model.tip_position_and_jacobian(q)
        if frame == FRAME_TIP:
            velocity = rotation @ velocity
        elif frame != FRAME_BASE:
            raise ValueError(f'tip velocity: unknown frame {frame!r} '
                             f'(expected {FRAME_BASE!r} or {FRAME_TIP!r})')
        hessian = J.T @ J + self._regulariser
        gradient = J.T @ _bounded_request(velocity, dt)
        return self._constrained_step(q, hessian, gradient, dt, measured_racks)

    def bend_rate_step(self, q, rates, dt: float, measured_racks=None) -> StepResult:
        """Change the bending vectors at ``rates`` = (du_1, dv_1, ...) rad/s."""
        q = self.model.check_configuration(q)
        rates = _finite_vector(rates, self.model.n_dof, 'bend rates')
        dt = _check_dt(dt)
        return self._constrained_step(q, self._identity, _bounded_request(rates, dt), dt,
                                      measured_racks)

    def homing_step(self, q, dt: float, measured_racks=None) -> StepResult:
        """Move towards straight (q = 0), the most bent segment at ``home_speed``."""
        q = self.model.check_configuration(q)
        dt = _check_dt(dt)
        largest = float(np.max(self.model.bend_angles(q)))
        scale = 1.0 if largest <= self.settings.home_speed * dt else (
            self.settings.home_speed * dt / largest)
        return self._constrained_step(q, self._identity, -scale * q, dt, measured_racks)

    # -- limits ------------------------------------------------------------

    def _rack_bounds(self, racks: np.ndarray, measured_racks) -> _RackBox:
        """Per-actuator box (lo, hi), and where the following window set a side."""
        lo = -self._travel
        hi = self._travel
        follow_lo = follow_hi = self._no_actuators
        window = self.settings.following_window
        if measured_racks is not None and window is not None:
            measured = self.model.tendon_loads(_finite_vector(measured_racks, len(self._travel), 'measured racks'))
            follow_lo = measured - window > lo
            follow_hi = measured + window < hi
            lo = np.maximum(lo, measured - window)
            hi = np.minimum(hi, measured + window)
        # widened to contain the present racks: never further out, back in allowed
        return _RackBox(np.minimum(lo, racks), np.maximum(hi, racks), follow_lo, follow_hi)

    def _rack_limit_name(self, actuator: int, upper: bool, box: _RackBox) -> str:
        if (box.follow_hi if upper else box.follow_lo)[actuator]:
            return 'following'
        return f'{self._actuator_names[actuator]}.travel'

    def _constrained_step(self, q, hessian, gradient, dt, measured_racks) -> StepResult:
        """Steps 2 and 3 of the module docstring: argmin 1/2 dq'H dq - g'dq within every limit."""
        racks = self._M @ q
        box = self._rack_bounds(racks, measured_racks)
        bends = q.reshape(-1, 2)
        theta = np.hypot(bends[:, 0], bends[:, 1])
        theta_limit = np.maximum(self.model.max_bend, theta)  # widened, like the rack box
        dq, gradient, speed_limits = self._speed_scaled_request(hessian, gradient, dt)
        linear = self._linear_limits(bends, theta, theta_limit, racks, box)
        dq, slid_along = self._slide_along_limits(hessian, gradient, dq, linear)
        dq, bend_limits = self._onto_bend_disks(q, dq, theta_limit)
        new_q, new_loads, box_limits = self._scaled_into_box(q, dq, racks, box, dt)
        limits = speed_limits | slid_along | bend_limits | box_limits
        # the limits hold for the loads M q; the racks are never further out nor faster (tendon_loads)
        return StepResult(new_q, self.model.racks_from_loads(new_loads), tuple(sorted(limits)))

    def _speed_scaled_request(self, hessian, gradient, dt):
        """The unconstrained step, scaled back uniformly to the rack speeds: (dq, gradient, limits).

        Speed first: the active set then works on what this period can reach,
        and a huge request stays finite.
        """
        dq = np.linalg.solve(hessian, gradient)
        speed_ratios = np.abs(self._M @ dq) / (self._max_speed * dt)
        speed_ratio = float(np.max(speed_ratios))
        if speed_ratio > 1.0:
            dq /= speed_ratio
            fastest = np.flatnonzero(speed_ratios >= speed_ratio * (1 - 1e-9))
            return dq, gradient / speed_ratio, {f'{self._actuator_names[i]}.speed' for i in fastest}
        return dq, gradient, set()

    def _linear_limits(self, bends, theta, theta_limit, racks, box: _RackBox) -> _LinearLimits:
        """The bend limits of the bent segments and the rack box, as rows ``G dq <= h``."""
        bent = np.flatnonzero(theta > _TOLERANCE)  # a straight segment's bend row has no direction
        G_bend = np.zeros((bent.size, bends.size))
        G_bend[np.arange(bent.size), 2 * bent] = bends[bent, 0] / theta[bent]
        G_bend[np.arange(bent.size), 2 * bent + 1] = bends[bent, 1] / theta[bent]
        G = np.concatenate([G_bend, self._G_racks])
        h = np.concatenate([theta_limit[bent] - theta[bent],
                            (box.hi - racks) / self._row_norms, (racks - box.lo) / self._row_norms])
        return _LinearLimits(G, h, bent, box)

    def _linear_limit_name(self, linear: _LinearLimits, row: int) -> str:
        if row < linear.bent.size:
            return f'{self._segment_names[linear.bent[row]]}.bend_angle'
        row -= linear.bent.size
        n_act = len(self._actuator_names)
        return self._rack_limit_name(row % n_act, row < n_act, linear.box)

    def _slide_along_limits(self, hessian, gradient, dq, linear: _LinearLimits):
        """Step 2: the active set, one most-violated limit at a time: (dq, limits held)."""
        active: list[int] = []
        for _ in range(min(self.settings.max_active_constraints, dq.size)):
            violation = linear.G @ dq - linear.h
            violation[active] = -np.inf
            worst = int(np.argmax(violation))
            if violation[worst] <= _TOLERANCE:
                break
            active.append(worst)
            dq = _solve_with_equalities(hessian, gradient, linear.G[active], linear.h[active])
        return dq, {self._linear_limit_name(linear, row) for row in active}

    def _onto_bend_disks(self, q, dq, theta_limit):
        """Step 3a: every bend radially onto its (widened) disk: (dq, limits)."""
        target = (q + dq).reshape(-1, 2)
        target_theta = np.hypot(target[:, 0], target[:, 1])
        over = target_theta > theta_limit
        limits = set()
        if np.any(over):
            target[over] *= (theta_limit[over] / target_theta[over])[:, None]
            limits.update(f'{self._segment_names[k]}.bend_angle' for k in np.flatnonzero(over))
        # from the target even when nothing moved: (q + dq) - q is not always dq
        return target.reshape(-1) - q, limits

    def _scaled_into_box(self, q, dq, racks, box: _RackBox, dt):
        """Step 3b: one uniform scale for the rack boxes and the rack speeds: (q, racks, limits)."""
        M = self._M
        d_racks = M @ dq
        with np.errstate(divide='ignore', invalid='ignore', over='ignore'):  # inf: no bound
            to_box = np.where(d_racks > 0, (box.hi - racks) / d_racks,
                              np.where(d_racks < 0, (box.lo - racks) / d_racks, np.inf))
            to_speed = np.where(d_racks != 0, self._max_speed * dt / np.abs(d_racks), np.inf)
        scale = min(1.0, float(np.min(to_box)), float(np.min(to_speed)))
        scale = max(scale, 0.0)
        limits = set()
        if scale < 1.0:
            for i in np.flatnonzero(to_box <= scale * (1 + 1e-9)):
                limits.add(self._rack_limit_name(i, d_racks[i] > 0, box))
            for i in np.flatnonzero(to_speed <= scale * (1 + 1e-9)):
                limits.add(f'{self._actuator_names[i]}.speed')
        new_q = q + scale * dq
        new_racks = M @ new_q
        # Rounding may put a rack one ulp past its bound: clamp the last bit.
        if np.any(new_racks > box.hi) or np.any(new_racks < box.lo):
            new_q = q + scale * (1 - 1e-9) * dq
            new_racks = M @ new_q
        return new_q, new_racks, limits


class BacklashCompensator:
    """Per-pair dead-band compensation between the tendon map and the racks.

    When a rack reverses, its pair's slack (``backlash`` m of rack travel) must
    be taken up before the other tendon pulls. The compensator keeps an offset
    that moves to ``+backlash/2`` while the rack advances and ``-backlash/2``
    while it retreats, within what is left of the rack's speed limit in that
    period. While a pinion crosses its play the tendons do not move, so a rack
    that reverses at its speed limit would leave nothing for the take-up and
    its tendons a whole play behind the model. ``take_up_share`` therefore
    says how much of a step to make so that every reversing rack keeps at
    least ``share`` of its speed for its take-up (all it needs, if less); 0
    leaves it only what the step leaves. Below 1, a rack that barely moves
    never holds the others back (the step leaves its take-up enough), and no
    step is shortened to nothing. The controller keeps the racks
    ``backlash/2`` inside their travel, so neither limit is crossed.
    """

    def __init__(self, model: CatheterModel, share: float = 0.0):
        share = float(share)
        if not 0.0 <= share < 1.0:
            raise ValueError(f'backlash_take_up_share: {share} must be >= 0 and < 1')
        robot = model.robot
        self._model = model
        self.share = share
        self._half_band = robot.array('backlash') / 2
        self._max_speed = robot.array('max_speed')
        self.offset = np.zeros(robot.n_actuators)
        self._side = np.zeros(robot.n_actuators)
        self.slowing = np.zeros(robot.n_actuators, dtype=bool)   # the racks that shortened the last step

    def reset(self) -> None:
        self.offset[:] = 0.0
        self._side[:] = 0.0
        self.slowing[:] = False

    def _sides(self, moved) -> np.ndarray:
        return np.where(moved > _TOLERANCE, 1.0, np.where(moved < -_TOLERANCE, -1.0, self._side))

    def take_up_share(self, racks_before, racks_after, dt: float) -> float:
        """How much (0..1) of a step from ``racks_before`` to ``racks_after`` (m) to make.

        The same share of the step for every rack (the tip keeps its
        direction) leaves each reversing rack ``share`` of its speed limit for
        its take-up, or what that needs if less, or what the whole step leaves
        if more. The racks that set it are in ``slowing``.
        """
        before = np.asarray(racks_before, dtype=float)
        after = np.asarray(racks_after, dtype=float)
        moved = after - before
        side = self._side = self._sides(moved)   # kept by command() if the shortened step is ~0
        limit = self._max_speed * dt
        needed = np.abs(side * self._half_band - self.offset)
        take_up = np.minimum(needed, np.maximum(limit - np.abs(moved), self.share * limit))
        room = np.maximum(limit - take_up, 0.0)
        over = (take_up > 0.0) & (np.abs(moved) > room)
        self.slowing = over
        if not np.any(over):
            return 1.0
        # The racks are a monotone map of the loads (CatheterModel.tendon_loads), which
        # move linearly with the share: the share at which a rack has moved just its room.
        loads = self._model.tendon_loads
        start = loads(before)
        reach = loads(before + np.sign(moved) * room) - start
        return float(np.clip(np.min(reach[over] / (loads(after) - start)[over]), 0.0, 1.0))

    def command(self, racks_before, racks_after, dt: float) -> np.ndarray:
        """Rack command (m) for the tendon-map racks ``racks_after`` (m)."""
        before = np.asarray(racks_before, dtype=float)
        after = np.asarray(racks_after, dtype=float)
        moved = after - before
        self._side = self._sides(moved)
        budget = np.maximum(self._max_speed * dt - np.abs(moved), 0.0)
        self.offset += np.clip(self._side * self._half_band - self.offset, -budget, budget)
        return after + self.offset

    def tendon_racks(self, measured_racks) -> np.ndarray:
        """Measured racks (m) with the present offset removed, for the tendon map."""
        return np.asarray(measured_racks, dtype=float) - self.offset


def _solve_with_equalities(hessian, gradient, G, h) -> np.ndarray:
    """argmin 1/2 dq'H dq - g'dq subject to G dq = h (KKT system)."""
    n, m = hessian.shape[0], G.shape[0]
    kkt = np.zeros((n + m, n + m))
    kkt[:n, :n] = hessian
    kkt[:n, n:] = G.T
    kkt[n:, :n] = G
    rhs = np.concatenate([gradient, h])
    try:
        return np.linalg.solve(kkt, rhs)[:n]
    except np.linalg.LinAlgError:
        # dependent active rows (e.g. two limits of the same direction)
        return np.linalg.lstsq(kkt, rhs, rcond=None)[0][:n]


def _bounded_request(rate: np.ndarray, dt: float) -> np.ndarray:
    """``rate * dt``, shrunk (same direction) to at most _MAX_REQUEST."""
    largest = float(np.max(np.abs(rate)))
    if largest == 0.0:
        return np.zeros_like(rate)
    unit = rate / largest  # scaled first: the norm of 1e200s would overflow
    unit_norm = float(np.linalg.norm(unit))
    with np.errstate(over='ignore'):
        size = unit_norm * largest * dt
    return unit / unit_norm * min(size, _MAX_REQUEST)


def _finite_vector(values, size: int, what: str) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{what}: not numbers') from None
    if array.shape != (size,):
        raise ValueError(f'{what}: expected {size} values, got shape {array.shape}')
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{what}: not finite ({array.tolist()})')
    return array


def _check_dt(dt) -> float:
    dt = float(dt)
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f'dt: {dt} s must be finite and > 0')
    return dt

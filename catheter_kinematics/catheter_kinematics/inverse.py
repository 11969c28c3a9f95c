"""Inverse kinematics of the model: the configuration that puts the tip at a pose.

Five unknowns for the default robot (u, v of two segments and the
insertion) against five conditions (tip position, heading direction),
solved by damped Gauss-Newton on the pure model, inside the bend limits and
the insertion travel. No rclpy here.
"""

import numpy as np

BEND_MARGIN = 0.95  # plan inside the bend limits, never on them


def _residual(model, x, point, direction, weight):
    frames = model.forward_kinematics(x[:-1], x[-1])
    tip, heading = frames[-1][:3, 3], frames[-1][:3, 2]
    return np.concatenate([tip - point, weight * (heading - direction)])


def _clamp(model, x, insertion_limits):
    b = x[:-1].reshape(-1, 2).copy()
    norms = np.hypot(b[:, 0], b[:, 1])
    limits = BEND_MARGIN * model.max_bend
    scale = np.where(norms > limits, limits / np.maximum(norms, 1e-300), 1.0)
    b *= scale[:, None]
    return np.concatenate([b.ravel(), [np.clip(x[-1], *insertion_limits)]])


def solve_tip_pose(model, point, direction, insertion_limits, start, iterations=60,
                   heading_weight=0.05, damping=1e-6):
    """Damped Gauss-Newton for (q, insertion) with the tip at ``point`` heading ``direction``.

    ``heading_weight`` (m) trades a heading error of 1 against a position
    error in metres. Returns (q, insertion, residual norm).
    """
    x = _clamp(model, np.asarray(start, dtype=float), insertion_limits)
    step = 1e-7
    for _ in range(iterations):
        r = _residual(model, x, point, direction, heading_weight)
        J = np.empty((r.size, x.size))
        for j in range(x.size):
            dx = np.zeros_like(x)
            dx[j] = step
            J[:, j] = (_residual(model, x + dx, point, direction, heading_weight)
                       - _residual(model, x - dx, point, direction, heading_weight)) / (2 * step)
        delta = np.linalg.solve(J.T @ J + damping * np.eye(x.size), -J.T @ r)
        x = _clamp(model, x + delta, insertion_limits)
        if np.linalg.norm(delta) < 1e-10:
            break
    r = _residual(model, x, point, direction, heading_weight)
    return x[:-1], float(x[-1]), float(np.linalg.norm(r))

"""The demo's figure, from the recorded states: front and side views of the session.

Pure matplotlib and the model (no rclpy): the scene's vessels, branches and
rings (green when reached, red when not), backbone snapshots (segment 1
blue, segment 2 orange, later ones darker) and the tip path, all in
``catheter_base`` (m).
"""

import math

import numpy as np

from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default as default_robot

SNAPSHOT_PERIOD = 2.0  # s between backbone snapshots in the figure
BACKBONE_POINTS = 10   # points per segment of a drawn backbone


def snapshots(samples, period=SNAPSHOT_PERIOD):
    """(q, insertion) every ``period`` s of ``samples`` ((time s, q, insertion m)), and the last."""
    chosen, last = [], -math.inf
    for t, q, insertion in samples:
        if t - last >= period:
            chosen.append((q, insertion))
            last = t
    if samples:
        chosen.append(tuple(samples[-1][1:]))  # the final pose
    return chosen


def save_figure(path, scene, samples, reached=()):
    """Write the figure to ``path`` (PNG).

    ``samples``: the measured configuration over time, (monotonic s, bending
    vectors q rad, insertion m), as the demo's observer recorded it from
    catheter_state; ``reached``: the names of the targets reached.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    model = CatheterModel(default_robot())
    reached = set(reached)
    fig, axes = plt.subplots(1, 2, figsize=(11, 6.5))
    tips = (np.array([model.forward_kinematics(q, ins)[-1][:3, 3] for _, q, ins in samples])
            if samples else np.zeros((0, 3)))
    poses = snapshots(samples)
    n = BACKBONE_POINTS
    for ax, (h, label) in zip(axes, [(0, 'x'), (1, 'y')]):
        for vessel in scene.vessels:
            for side in (-1, 1):
                ax.plot([vessel.start[h] + side * vessel.radius, vessel.end[h] + side * vessel.radius],
                        [vessel.start[2], vessel.end[2]], color='0.7', lw=1)
        for branch in scene.branches:
            a, b = branch.point(branch.ostium), branch.point(branch.ostium + branch.length)
            colour = ('tab:green' if branch.name in reached else 'tab:red') if branch.target else '0.8'
            ax.plot([a[h], b[h]], [a[2], b[2]], color=colour, lw=6, alpha=0.35, solid_capstyle='round')
            if branch.target:
                ax.annotate(branch.name, (b[h], b[2]), fontsize=8)
        for ring in scene.rings:
            colour = 'tab:green' if ring.name in reached else 'tab:red'
            ax.plot([ring.center[h] - ring.inner_radius, ring.center[h] + ring.inner_radius],
                    [ring.center[2]] * 2, color=colour, lw=3)
            ax.annotate(ring.name, (ring.center[h] + ring.outer_radius, ring.center[2]), fontsize=8)
        for i, (q, ins) in enumerate(poses):
            points = model.backbone_points(q, n, ins)
            shade = 0.25 + 0.75 * (i + 1) / len(poses)
            ax.plot([0.0, 0.0], [min(scene.insertion_limits[0], 0.0) - 0.02, ins], color='0.5', lw=1)  # the shaft
            ax.plot(points[:n + 1, h], points[:n + 1, 2], color='tab:blue', alpha=shade, lw=1.5)
            ax.plot(points[n:, h], points[n:, 2], color='tab:orange', alpha=shade, lw=1.5)
        if len(tips):
            ax.plot(tips[:, h], tips[:, 2], color='k', lw=0.8, label='tip path')
        ax.set_xlabel(f'{label} (m)')
        ax.set_ylabel('z (m), along the stage')
        ax.set_aspect('equal')
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(4))
        ax.grid(alpha=0.3)
    axes[0].set_title('front view (x-z)')
    axes[1].set_title('side view (y-z)')
    fig.suptitle(f'{scene.name}: {len(reached)}/{len(scene.targets)} targets reached '
                 '(blue: segment 1, orange: segment 2, later snapshots darker)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

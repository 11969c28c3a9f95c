"""The demo's figure, from the recorded states: front and side views of the session.

Pure matplotlib and the model (no rclpy): the scene's vessels, branches and
rings (green when reached, red when not), backbone snapshots (segment 1
blue, segment 2 orange, later ones darker) and the tip path, all in
``catheter_base`` (m). A physical session (sim_node's physics backend) is
drawn from what the physics published instead of the model: the lumen as
outlines (a branch's walls, not a thick line: where the catheter met them
shows), the physical backbone's snapshots and its tip path, and the wall
contacts as dots coloured by their force.
"""

import math

import numpy as np

from catheter_kinematics.model import CatheterModel
from catheter_kinematics.robot import default as default_robot

SNAPSHOT_PERIOD = 2.0  # s between backbone snapshots in the figure
BACKBONE_POINTS = 10   # points per segment of a drawn backbone
CONTACT_DOT = 9        # points², a contact's dot


def snapshots(samples, period=SNAPSHOT_PERIOD):
    """What follows the time of ``samples`` ((time s, ...)) every ``period`` s, and the last one's:
    (q, insertion) of catheter_state samples, (points,) of backbone samples."""
    chosen, last = [], -math.inf
    for t, *rest in samples:
        if t - last >= period:
            chosen.append(tuple(rest))
            last = t
    if samples:
        chosen.append(tuple(samples[-1][1:]))  # the final pose
    return chosen


def tube_outline(start, end, radius, h):
    """The two walls of a tube from ``start`` to ``end`` (m) seen in the (``h``, z) plane: its
    silhouette, two lines ``radius`` either side of the projected axis ((2, 2, 2): wall, end, coordinate).
    A tube seen end-on (its axis across the view) is None: its outline is a circle."""
    start, end = np.asarray(start, float)[[h, 2]], np.asarray(end, float)[[h, 2]]
    axis = end - start
    length = float(np.linalg.norm(axis))
    if length < 1e-9:
        return None
    normal = np.array([-axis[1], axis[0]]) / length
    return np.array([[start + side * radius * normal, end + side * radius * normal] for side in (-1, 1)])


def _draw_branch(ax, branch, h, colour, outline):
    a, b = branch.point(branch.ostium), branch.point(branch.ostium + branch.length)
    walls = tube_outline(a, b, branch.radius, h) if outline else None
    if walls is not None:
        for wall in walls:
            ax.plot(wall[:, 0], wall[:, 1], color=colour, lw=1)
        ax.plot(walls[:, 1, 0], walls[:, 1, 1], color=colour, lw=1)   # the far end
    elif outline:   # end-on
        angles = np.linspace(0.0, 2 * np.pi, 49)
        ax.plot(b[h] + branch.radius * np.cos(angles), b[2] + branch.radius * np.sin(angles), color=colour, lw=1)
    else:
        ax.plot([a[h], b[h]], [a[2], b[2]], color=colour, lw=6, alpha=0.35, solid_capstyle='round')
    return b


def save_figure(path, scene, samples, reached=(), backbones=(), contacts=()):
    """Write the figure to ``path`` (PNG).

    ``samples``: the measured configuration over time, (monotonic s, bending
    vectors q rad, insertion m), as the demo's observer recorded it from
    catheter_state; ``reached``: the names of the targets reached;
    ``backbones``: the physical centreline over time, (monotonic s, (N, 3) m
    base to tip), from sim_node's ``backbone`` (empty: the model's shape is
    drawn); ``contacts``: wall contacts, (monotonic s, x, y, z m, force N).
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    model = CatheterModel(default_robot())
    reached = set(reached)
    physical = len(backbones) > 0
    fig, axes = plt.subplots(1, 2, figsize=(11, 6.5))
    if physical:
        tips = np.array([points[-1] for _, points in backbones])
    elif samples:
        tips = np.array([model.forward_kinematics(q, ins)[-1][:3, 3] for _, q, ins in samples])
    else:
        tips = np.zeros((0, 3))
    poses = snapshots(backbones if physical else samples)
    contacts = np.asarray(contacts, dtype=float).reshape(-1, 5)
    force_scale = max(float(contacts[:, 4].max()), 1e-3) if len(contacts) else 1.0  # N
    dots = None
    n = BACKBONE_POINTS
    for ax, (h, label) in zip(axes, [(0, 'x'), (1, 'y')]):
        for vessel in scene.vessels:
            for side in (-1, 1):
                ax.plot([vessel.start[h] + side * vessel.radius, vessel.end[h] + side * vessel.radius],
                        [vessel.start[2], vessel.end[2]], color='0.7', lw=1)
        for branch in scene.branches:
            colour = ('tab:green' if branch.name in reached else 'tab:red') if branch.target else '0.8'
            end = _draw_branch(ax, branch, h, colour, physical)
            if branch.target:
                ax.annotate(branch.name, (end[h], end[2]), fontsize=8)
        for ring in scene.rings:
            colour = 'tab:green' if ring.name in reached else 'tab:red'
            ax.plot([ring.center[h] - ring.inner_radius, ring.center[h] + ring.inner_radius],
                    [ring.center[2]] * 2, color=colour, lw=3)
            ax.annotate(ring.name, (ring.center[h] + ring.outer_radius, ring.center[2]), fontsize=8)
        for i, pose in enumerate(poses):
            shade = 0.25 + 0.75 * (i + 1) / len(poses)
            if physical:
                points, = pose
                ax.plot(points[:, h], points[:, 2], color='tab:blue', alpha=shade, lw=1.5)
                continue
            q, ins = pose
            points = model.backbone_points(q, n, ins)
            ax.plot([0.0, 0.0], [min(scene.insertion_limits[0], 0.0) - 0.02, ins], color='0.5', lw=1)  # the shaft
            ax.plot(points[:n + 1, h], points[:n + 1, 2], color='tab:blue', alpha=shade, lw=1.5)
            ax.plot(points[n:, h], points[n:, 2], color='tab:orange', alpha=shade, lw=1.5)
        if len(tips):
            ax.plot(tips[:, h], tips[:, 2], color='k', lw=0.8, label='tip path')
        if len(contacts):
            dots = ax.scatter(contacts[:, 1 + h], contacts[:, 3], c=contacts[:, 4], s=CONTACT_DOT, cmap='plasma',
                              vmin=0.0, vmax=force_scale, zorder=3)
        ax.set_xlabel(f'{label} (m)')
        ax.set_ylabel('z (m), along the stage')
        ax.set_aspect('equal')
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(4))
        ax.grid(alpha=0.3)
    axes[0].set_title('front view (x-z)')
    axes[1].set_title('side view (y-z)')
    legend = ('physical backbone, later snapshots darker' + ('; dots: wall contacts' if len(contacts) else '')
              if physical else 'blue: segment 1, orange: segment 2, later snapshots darker')
    fig.suptitle(f'{scene.name}: {len(reached)}/{len(scene.targets)} targets reached ({legend})')
    fig.tight_layout()
    if dots is not None:   # after the layout, which a colorbar shared by both views confuses
        fig.colorbar(dots, ax=list(axes), shrink=0.6, label='wall contact force (N)')
    fig.savefig(path, dpi=110)
    plt.close(fig)

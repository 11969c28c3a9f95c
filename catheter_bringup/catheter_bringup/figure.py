"""The demo's figure, from the recorded states: front and side views of the session.

Pure matplotlib and the model (no rclpy), the patient upright whatever the
access (catheter_base turned onto the scene file's axes: from above its z
runs caudally): the scene's vessels (each lumen's
two walls at +-r(s) off its projected centreline), branches and rings (green
when reached, red when not), a stent graft (its walls and a light fill) and
its fenestrations (rings, seen as ellipses), backbone snapshots (segment 1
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
from catheter_navigation.drawing import circle, drawn_centreline, outline, patient_axes

SNAPSHOT_PERIOD = 2.0  # s between backbone snapshots in the figure
BACKBONE_POINTS = 10   # points per segment of a drawn backbone
CONTACT_DOT = 9        # points², a contact's dot
VESSEL = '0.7'
GRAFT = 'tab:purple'
FENESTRATION = 'tab:cyan'
AXES = {0: (np.array([1.0, 0.0, 0.0]), 'x'), 1: (np.array([0.0, 1.0, 0.0]), 'y')}   # the views' right axes
UP = np.array([0.0, 0.0, 1.0])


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


def lumen_outline(rows, h):
    """The two walls of a lumen along [[x, y, z, r], ...] (m) seen in the (``h``, z) plane: its
    silhouette, ``r`` either side of the projected centreline ((2, N, 2): wall, point, coordinate). A
    lumen seen end-on (its centreline across the view) is None: its outline is a circle."""
    walls = outline(rows, AXES[h][0], UP)
    return None if walls is None else np.array(walls)


def _draw_walls(ax, rows, h, colour, far_end=False, lw=1.0):
    """``rows`` already on the patient's axes."""
    walls = lumen_outline(rows, h)
    if walls is None:   # end-on
        end = np.asarray(rows[-1], float)
        angles = np.linspace(0.0, 2 * np.pi, 49)
        ax.plot(end[h] + end[3] * np.cos(angles), end[2] + end[3] * np.sin(angles), color=colour, lw=lw)
        return None
    for wall in walls:
        ax.plot(wall[:, 0], wall[:, 1], color=colour, lw=lw)
    if far_end:
        ax.plot(walls[:, -1, 0], walls[:, -1, 1], color=colour, lw=lw)
    return walls


def ratio_hint(ax):
    """Width over height of what ``ax`` holds so far."""
    return ax.dataLim.width / max(ax.dataLim.height, 1e-9)


def _turned(rows, turn):
    """[[x, y, z, r], ...] with the points turned onto the patient's axes (rows of ``turn``)."""
    rows = np.array(rows, dtype=float)
    rows[:, :3] = rows[:, :3] @ turn.T
    return rows


def _draw_branch(ax, branch, h, colour, outline_it, turn):
    rows = _turned(drawn_centreline(branch.centreline, start=branch.ostium), turn)
    end = np.asarray(rows[-1][:3])
    if outline_it:
        _draw_walls(ax, rows, h, colour, far_end=True)
    else:
        line = np.asarray(rows)
        ax.plot(line[:, h], line[:, 2], color=colour, lw=6, alpha=0.35, solid_capstyle='round')
    return end


def _draw_graft(ax, graft, h, turn):
    walls = _draw_walls(ax, _turned(drawn_centreline(graft.centreline), turn), h, GRAFT, far_end=False, lw=0.8)
    if walls is not None:
        ax.fill(np.concatenate([walls[0, :, 0], walls[1, ::-1, 0]]),
                np.concatenate([walls[0, :, 1], walls[1, ::-1, 1]]), color=GRAFT, alpha=0.12, lw=0)
    for hole in graft.fenestrations:
        ring = circle(hole.centre, hole.normal, hole.radius) @ turn.T
        ax.plot(ring[:, h], ring[:, 2], color=FENESTRATION, lw=1.2, zorder=3)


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
    turn = patient_axes(scene)   # catheter_base onto the patient's axes: every point drawn goes through it
    upright = not np.allclose(turn, np.eye(3))
    fig, axes = plt.subplots(1, 2, figsize=(11, 6.5))
    if physical:
        tips = np.array([points[-1] for _, points in backbones]).reshape(-1, 3) @ turn.T
    elif samples:
        tips = np.array([model.forward_kinematics(q, ins)[-1][:3, 3] for _, q, ins in samples]) @ turn.T
    else:
        tips = np.zeros((0, 3))
    poses = snapshots(backbones if physical else samples)
    contacts = np.asarray(contacts, dtype=float).reshape(-1, 5).copy()
    contacts[:, 1:4] = contacts[:, 1:4] @ turn.T
    force_scale = max(float(contacts[:, 4].max()), 1e-3) if len(contacts) else 1.0  # N
    dots = None
    n = BACKBONE_POINTS
    for ax, (h, label) in zip(axes, [(0, 'x'), (1, 'y')]):
        for vessel in scene.vessels:
            _draw_walls(ax, _turned(drawn_centreline(vessel.centreline), turn), h, VESSEL)
        for graft in scene.grafts:
            _draw_graft(ax, graft, h, turn)
        for branch in scene.branches:
            colour = ('tab:green' if branch.name in reached else 'tab:red') if branch.target else '0.8'
            end = _draw_branch(ax, branch, h, colour, physical, turn)
            if branch.target:
                ax.annotate(branch.name, (end[h], end[2]), fontsize=8)
        for ring in scene.rings:
            colour = 'tab:green' if ring.name in reached else 'tab:red'
            centre = turn @ ring.center
            ax.plot([centre[h] - ring.inner_radius, centre[h] + ring.inner_radius],
                    [centre[2]] * 2, color=colour, lw=3)
            ax.annotate(ring.name, (centre[h] + ring.outer_radius, centre[2]), fontsize=8)
        for i, pose in enumerate(poses):
            shade = 0.25 + 0.75 * (i + 1) / len(poses)
            if physical:
                points = np.asarray(pose[0], dtype=float) @ turn.T
                ax.plot(points[:, h], points[:, 2], color='tab:blue', alpha=shade, lw=1.5)
                continue
            q, ins = pose
            points = model.backbone_points(q, n, ins) @ turn.T
            shaft = np.array([[0.0, 0.0, min(scene.insertion_limits[0], 0.0) - 0.02], [0.0, 0.0, ins]]) @ turn.T
            ax.plot(shaft[:, h], shaft[:, 2], color='0.5', lw=1)  # the shaft
            ax.plot(points[:n + 1, h], points[:n + 1, 2], color='tab:blue', alpha=shade, lw=1.5)
            ax.plot(points[n:, h], points[n:, 2], color='tab:orange', alpha=shade, lw=1.5)
        if len(tips):
            ax.plot(tips[:, h], tips[:, 2], color='k', lw=0.8, label='tip path')
        if len(contacts):
            dots = ax.scatter(contacts[:, 1 + h], contacts[:, 3], c=contacts[:, 4], s=CONTACT_DOT, cmap='plasma',
                              vmin=0.0, vmax=force_scale, zorder=3)
        ax.set_xlabel(f'{label} (m)' + (" (the patient's left)" if upright and h == 0 else
                                          ' (posterior)' if upright else ''))
        ax.set_ylabel('cranial (m), from the stage' if upright else 'z (m), along the stage')
        ax.set_aspect('equal')
        ratio = ratio_hint(ax)   # a narrow view gets fewer ticks, so that their labels do not overlap
        ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(4 if ratio > 0.4 else 3 if ratio > 0.2 else 2))
        ax.grid(alpha=0.3)
    # a tall scene (an aorta with its thoracic part and the iliacs) gets a narrower figure, not white space
    ratio = max(ratio_hint(ax) for ax in axes)
    fig.set_size_inches(min(11.0, max(7.0, 2 * 5.0 * ratio + 3.0)), 6.5)
    axes[0].set_title('front view (x-z)')
    axes[1].set_title('side view (y-z)')
    legend = ('physical backbone, later snapshots darker' + ('; dots: wall contacts' if len(contacts) else '')
              if physical else 'blue: segment 1, orange: segment 2, later snapshots darker')
    # a scene of several accesses runs a session per access: the title says which
    access = (f', {scene.access} access' if len(scene.accesses) > 1 else '')
    fig.suptitle(f'{scene.name}{access}: {len(reached)}/{len(scene.targets)} targets reached\n({legend})',
                 fontsize=10)
    fig.tight_layout()
    if dots is not None:   # after the layout, which a colorbar shared by both views confuses
        fig.colorbar(dots, ax=list(axes), shrink=0.6, label='wall contact force (N)')
    fig.savefig(path, dpi=110)
    plt.close(fig)

"""Stepping the physical catheter: racks and stage in, shape, tensions and contacts out; no rclpy.

:class:`CatheterPhysics` takes the rack displacements and the stage position
(as the rack dynamics of the handle make them), advances MuJoCo in whole
timesteps and reads the backbone, the tip, the tendon pulls and the wall
contacts. When a step goes wrong (NaN, a joint spinning, the catheter's
surface through a wall) it is recovered: the last good shape comes back at
rest, with the tendons relaxed to it, and their targets move on from there
towards the racks' (``recovery`` says why, ``recoveries`` counts them). A
caller never sees a NaN. Only when every step for ``STUCK_AFTER`` steps in a
row has to be recovered is the physics stuck (``fault`` says why): it then
holds the last good state until :meth:`CatheterPhysics.reset`.
"""

import dataclasses
import logging
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from catheter_kinematics.model import CatheterModel, quaternion_from_rotation
from catheter_kinematics.robot import ideal_transmission
from catheter_navigation.lumen import wall_depths

# MuJoCo's warnings (a NaN it reset) go to the log, not to a MUJOCO_LOG.TXT in the working directory;
# the step that met one is recovered and reported by step().
mujoco.set_mju_user_warning(logging.getLogger('mujoco').warning)

MAX_JOINT_SPEED = 1e3   # rad/s: far beyond any bend a tendon makes; only a diverging step gets there
STUCK_AFTER = 250       # steps in a row that each had to be recovered (0.5 s at 2 ms): stuck
# After a recovery the tendon targets move slower (halved each time, down to 1/64), then speed up
# again by this factor per good timestep (back to max_tendon_speed within about 0.3 s)
SLOWEST_AFTER_RECOVERY = 1.0 / 64.0
SPEED_RECOVERY_PER_STEP = 1.03
# Steps (at rest after each) that settle a chain laid along an access path onto the walls at reset:
# the laid path is not the shaft's rest shape, and released at once the shaft's springs swing the
# straight bending section against the far wall fast enough to go through it (7 mm at insertion 0);
# settled, the deepest point stays within 0.4 mm, and 100 steps (0.2 s) bring it to rest
SETTLE_STEPS = 100


class WallCheck:
    """Whether the catheter's surface is more than ``escape_depth`` into a wall: ``lumen.wall_depths`` of the
    backbone, the same decision for less.

    The depths cost about the same per lumen whatever the points, and most branches are far from the
    catheter: a branch every point is further from than ``escape_depth`` beyond its lumen (by its
    segments' bounding spheres), none of them in the cone past its far end, can only give a point a
    depth beyond ``escape_depth`` (never 0 nor the least of a point another lumen holds), and every vessel
    gives every point a finite one: so it is left out of the query. A branch a graft needs (a
    fenestration's target, a lumen the graft runs into) stays. The depth reported is then at least the
    deepest one.
    """

    def __init__(self, scene, clearance, escape_depth):
        from catheter_navigation.lumen import FAR_END_CONE, graft_hosts
        self.scene, self.clearance, self.escape_depth = scene, clearance, escape_depth
        needed = {h.target for g in scene.grafts for h in g.fenestrations}
        needed |= {lumen.name for g in scene.grafts for lumen in graft_hosts(scene, g) if lumen.kind == 'branch'}
        self._slope = math.tan(FAR_END_CONE)
        self._far = []
        for branch in scene.branches if scene.vessels else ():
            if branch.name in needed:
                continue
            line = branch.centreline
            self._far.append((branch.name, (line.points[:-1] + line.points[1:]) / 2.0,
                              line.segment_lengths / 2.0 + np.maximum(line.radii[:-1], line.radii[1:]),
                              line.points[-1], line.axes[-1], float(line.radii[-1])))
        self._scenes = {}

    def depth(self, points):
        """The deepest point's depth (m) beyond a lumen's wall, exact whenever it is within ``escape_depth``."""
        skipped = []
        for name, middles, reach, end, tangent, end_radius in self._far:
            apart = np.linalg.norm(points[:, None, :] - middles[None], axis=2) - reach[None]
            if float(np.min(apart)) + self.clearance <= self.escape_depth:
                continue
            past = (points - end) @ tangent
            off = np.linalg.norm(points - end - past[:, None] * tangent, axis=1)
            if np.any((past > 0.0) & (off <= end_radius + past * self._slope)):
                continue
            skipped.append(name)
        key = tuple(skipped)
        scene = self._scenes.get(key)
        if scene is None:
            scene = dataclasses.replace(self.scene, branches=tuple(b for b in self.scene.branches
                                                                    if b.name not in skipped))
            self._scenes[key] = scene
        return float(np.max(wall_depths(scene, points, clearance=self.clearance)))


@dataclass(frozen=True)
class Contact:
    position: np.ndarray   # m, catheter_base
    normal: np.ndarray     # unit, from the wall into the catheter
    force: float           # N, normal
    penetration: float     # m, >= 0
    wall: str              # wall name of the scene
    link: int              # link index along the backbone, 0 at the stage


class CatheterPhysics:
    """One physical catheter on its stage; deterministic: the same inputs give the same states."""

    def __init__(self, physics_model, kinematics, properties, scene=None, access=None):
        self.pm = physics_model
        self.access = access          # catheter_navigation.access_path.AccessPath, or None: the stage on catheter_base +z
        self.kinematics = kinematics  # catheter_kinematics.model.CatheterModel of the same robot
        # racks -> tendon lengths: the robot's geometry, its transmission ideal (see set_inputs)
        self.transmission = CatheterModel(ideal_transmission(kinematics.robot))
        self.pretension = properties.pretension          # N
        self.max_tendon_speed = properties.max_tendon_speed  # m/s the tendon targets move at most
        self.max_tension = properties.max_tension        # N: a tendon at the servo's current limit
        self.model = physics_model.model
        self.data = mujoco.MjData(self.model)
        self._shape = mujoco.MjData(physics_model.shape_model)  # scratch: the chain in a constant-curvature pose
        # The shape now, posed in the wall-less model (its bodies are the full model's: the walls are
        # world geoms): the full model's kinematics would pose its thousands of static wall geoms too
        self._pose = mujoco.MjData(physics_model.shape_model)
        self.scene = scene            # None: free space, no wall check
        self.escape_depth = properties.escape_depth  # m of the catheter's surface beyond a lumen wall
        self.radius = properties.radius
        self._wall_check = WallCheck(scene, self.radius, self.escape_depth) if scene is not None else None
        self._state_kind = mujoco.mjtState.mjSTATE_INTEGRATION   # all that the next step depends on
        self._good = np.zeros(mujoco.mj_stateSize(self.model, self._state_kind))
        self._actuator = np.array([r.actuator for r in physics_model.routes])
        self._sign = np.array([r.sign for r in physics_model.routes])
        self._link_of_geom = {int(g): i for i, g in enumerate(physics_model.link_geoms)}
        self._force = np.zeros(6)
        self._shaft_dofs = 2 * len(physics_model.chain.shaft_arc)   # the shaft's hinges come first in qpos
        self.reset()

    def reset(self, insertion=0.0):
        """Back to the straight catheter at ``insertion`` (m), at rest, time 0.

        With an access path the chain starts laid along it (the shaft and the
        bending section through the access vessel's bend), the racks straight.
        """
        mujoco.mj_resetData(self.model, self.data)
        if self.access is not None:
            arcs = np.concatenate([self.pm.chain.shaft_arc, self.access.shaft_length + self.pm.chain.joint_arc,
                                   [self.access.shaft_length + self.pm.chain.length]])
            self.data.qpos[:] = self.access.hinge_angles(insertion, arcs).ravel()   # (x, y) per joint
        self.time, self._remainder = 0.0, 0.0  # s of physics stepped; the part of a step still to come
        self.recovery = ''      # why the last step had to be recovered ('' when it did not)
        self.recoveries = 0     # steps recovered so far
        self.fault = ''         # why the physics is stuck ('' while it is not)
        self._in_a_row = 0      # steps recovered in a row
        self._speed_share = 1.0  # of max_tendon_speed the tendon targets move at (< 1 after a recovery)
        self._racks = None
        self.set_inputs(np.zeros(len(set(self._actuator))), insertion)
        self.data.ctrl[:] = self._targets
        mujoco.mj_forward(self.model, self.data)
        if self.access is not None:
            # the bending section is laid bent through the access vessel's bend: its tendons start
            # relaxed to that shape (held straight at once, it would spring into the wall), the chain
            # settles onto the walls, and the tendon targets move towards the racks' from there
            self._relax_tendons()
            for _ in range(SETTLE_STEPS):
                mujoco.mj_step(self.model, self.data)
                self.data.qvel[:] = 0.0
            mujoco.mj_forward(self.model, self.data)
            self._relax_tendons()
            self.data.time = 0.0
        self._pose_shape()
        self._save_good()

    def _relax_tendons(self):
        """Tendon targets at the lengths the tendons have now, at pretension."""
        self.data.ctrl[:] = self.data.ten_length - self.pretension / self.pm.tendon_stiffness

    def _save_good(self):
        mujoco.mj_getState(self.model, self.data, self._good, self._state_kind)

    def _pose_shape(self):
        """Pose the links at the positions now (mj_step leaves them posed before its last integration)."""
        self._pose.qpos[:] = self.data.qpos
        self._pose.mocap_pos[:], self._pose.mocap_quat[:] = self.data.mocap_pos, self.data.mocap_quat
        mujoco.mj_kinematics(self.pm.shape_model, self._pose)

    # -- inputs ------------------------------------------------------------

    def set_inputs(self, racks, insertion):
        """Rack displacements (m, one per actuator) and the stage's insertion (m along base z, or the access path).

        A rack pulls one tendon of its pair by its displacement and lets the
        other out as much: the tendon lengths of a continuous catheter whose
        racks stand there, linear in the racks however far they go. The chain
        of links is not continuous: its chord over each joint lengthens both
        tendons of a pair by a second-order term (with 0.4 mm sites, 30 um
        over a 36 deg segment), which would stretch the let-out tendon and
        fight the pulled one. So within the bend limits the targets are the
        chain's own tendon lengths in the constant-curvature pose the racks
        imply (the same to first order, and exact for the chain); beyond
        them, the pose is held at the limit and the rest of each rack's
        displacement pulls (lets out) its tendons one for one.

        Not the chain's lengths in the whole pose: with stretching tendons the
        racks go far beyond what bends the catheter to its limits (at a
        transmission gain of 0.2, five times), and the pose they imply bends
        each joint so far that the pulled tendon's chord (``2 (a cos(t/2) -
        r sin(t/2))`` for sites ``a`` either side of a joint at pitch radius
        ``r``) shrinks to nothing (at ``t = 2 atan(a / r)``, 54 deg a joint
        with the defaults) and then grows again: the target would turn back
        and the bend fall while the rack went on. The racks' map is the
        robot's geometry only (no transmission gains, no carryover): those
        describe how the physical tendons behave, which is this model's
        business, not its input's.
        """
        racks = np.asarray(racks, dtype=float)
        if not np.array_equal(racks, self._racks):
            self._racks = racks.copy()
            t = self.transmission
            implied = t.configuration_from_racks(racks)
            pose = t.within_bend_limits(implied)
            lengths = self._chain_lengths(pose)
            if not np.array_equal(pose, implied):   # each rack's displacement beyond the pose at the limits
                lengths -= self._sign * (racks - t.racks_from_configuration(pose))[self._actuator]
            self._targets = lengths - self.pretension / self.pm.tendon_stiffness
        if self.access is None:
            self.data.mocap_pos[self.pm.stage_mocap] = (0.0, 0.0, float(insertion))
        else:   # on the access path, turned with it
            position, rotation = self.access.stage_pose(float(insertion))
            x, y, z, w = quaternion_from_rotation(rotation)
            self.data.mocap_pos[self.pm.stage_mocap] = position
            self.data.mocap_quat[self.pm.stage_mocap] = (w, x, y, z)   # MuJoCo's order

    def chain_pose(self, q):
        """Hinge angles (x, y per joint) that bend the chain as configuration ``q`` (rad) bends a catheter."""
        b = np.asarray(q, dtype=float).reshape(-1, 2)
        c, s = np.cos(self.pm.chain.segment_frames), np.sin(self.pm.chain.segment_frames)
        u = c * b[:, 0] - s * b[:, 1]     # the bend in the links' frame (segment frames are turned)
        v = s * b[:, 0] + c * b[:, 1]
        share = self.pm.chain.joint_share
        seg = self.pm.chain.joint_segment
        # a turn about +y bends towards +x, one about +x towards -y
        return np.column_stack([-v[seg] * share, u[seg] * share]).ravel()

    def _chain_lengths(self, q):
        self._shape.qpos[:self._shaft_dofs] = 0.0   # the tendons start at the bending section's base
        self._shape.qpos[self._shaft_dofs:] = self.chain_pose(q)
        shape = self.pm.shape_model
        mujoco.mj_kinematics(shape, self._shape)
        mujoco.mj_comPos(shape, self._shape)
        mujoco.mj_tendon(shape, self._shape)
        return self._shape.ten_length.copy()

    # -- stepping ----------------------------------------------------------

    def step(self, duration):
        """Advance by ``duration`` s in whole timesteps (the rest carries over); False if recovered or stuck."""
        self._remainder += max(0.0, float(duration))
        steps = int(self._remainder / self.model.opt.timestep + 1e-9)
        self._remainder -= steps * self.model.opt.timestep
        if steps == 0:
            return not (self.recovery or self.fault)
        self.time += steps * self.model.opt.timestep
        if self.fault:
            return False
        warnings = self._bad_state_warnings()
        self._advance(steps)
        # mj_step leaves the body poses of the state before its last integration: the shape that is
        # checked, published and (if good) restored later is the one of the positions now
        self._pose_shape()
        # MuJoCo resets the state itself when it meets a NaN: that, too, is a step gone wrong
        failure = ('the state was not finite (MuJoCo reset it)' if self._bad_state_warnings() != warnings
                   else self._check())
        if failure:
            self._recover(failure)
            return False
        self.recovery, self._in_a_row = '', 0
        self._save_good()
        return True

    def _recover(self, failure):
        """The last good shape back, at rest, the tendons relaxed to it; stuck after STUCK_AFTER in a row.

        At rest: the velocity that carried the catheter into the wall would
        carry it there again. Relaxed: the tendon targets start again from the
        lengths the tendons have (at pretension) and move on towards the
        racks', at half the speed of the last time (a bend that meets a wall
        slows down; ``SPEED_RECOVERY_PER_STEP`` brings it back), so a command
        that straightens is followed at once.
        """
        self.recovery, self.recoveries, self._in_a_row = failure, self.recoveries + 1, self._in_a_row + 1
        stage = self.data.mocap_pos.copy(), self.data.mocap_quat.copy()
        mujoco.mj_setState(self.model, self.data, self._good, self._state_kind)
        self.data.mocap_pos[:], self.data.mocap_quat[:] = stage
        self.data.qvel[:] = 0.0
        self.data.qacc_warmstart[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._relax_tendons()
        self._speed_share = max(self._speed_share / 2.0, SLOWEST_AFTER_RECOVERY)
        self._pose_shape()
        self._save_good()
        if self._in_a_row >= STUCK_AFTER:
            self.fault = f'{failure}, {self._in_a_row} steps in a row'

    def _advance(self, steps):
        """``steps`` MuJoCo steps, the tendon targets moving towards the racks' at max_tendon_speed."""
        ctrl = self.data.ctrl
        if np.array_equal(ctrl, self._targets):
            mujoco.mj_step(self.model, self.data, nstep=steps)
            return
        lead = self.max_tension / self.pm.tendon_stiffness
        for _ in range(steps):
            limit = self._speed_share * self.max_tendon_speed * self.model.opt.timestep
            ctrl[:] = ctrl + np.clip(self._targets - ctrl, -limit, limit)
            # A rack whose tendon pulls at the servo's current limit stalls: its target goes no
            # further ahead of the tendon than that pull stretches it, so a command back is
            # followed at once, not after the rack's whole overshoot has been unwound.
            length = self.data.ten_length
            ctrl[:] = np.clip(ctrl, length - lead, length + lead)
            mujoco.mj_step(self.model, self.data)
            self._speed_share = min(1.0, self._speed_share * SPEED_RECOVERY_PER_STEP)

    def _bad_state_warnings(self):
        w, kinds = self.data.warning, mujoco.mjtWarning
        return tuple(int(w[i].number) for i in (kinds.mjWARN_BADQPOS, kinds.mjWARN_BADQVEL, kinds.mjWARN_BADQACC))

    def _check(self):
        d = self.data
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            return 'the state is not finite'
        speed = float(np.max(np.abs(d.qvel))) if d.qvel.size else 0.0
        if speed > MAX_JOINT_SPEED:
            return f'a joint turns at {speed:.3g} rad/s'
        if self.scene is not None:
            depth = self._wall_check.depth(self.backbone_points())
            if depth > self.escape_depth:
                return f"the catheter's surface is {1000 * depth:.1f} mm into a wall"
        return ''

    # -- outputs -----------------------------------------------------------

    def backbone_points(self):
        """Centreline, stage to tip: the stage, every joint (the shaft's first), the tip; (links + 1, 3) m."""
        d = self._pose
        bodies = self.pm.link_bodies
        tip = d.xpos[bodies[-1]] + d.xmat[bodies[-1]].reshape(3, 3)[:, 2] * (
            self.pm.chain.length - (self.pm.chain.joint_arc[-1] if len(self.pm.chain.joint_arc) else 0.0))
        return np.vstack([d.xpos[bodies], tip])

    def shape(self):
        """(backbone points (links + 1, 3) m, the link's rotation at each (links + 1, 3, 3), tip pose 4x4).

        The tip pose is the last link's frame at its end, in catheter_base.
        """
        points = self.backbone_points()
        mats = self._pose.xmat[self.pm.link_bodies].reshape(-1, 3, 3)
        frames = np.concatenate([mats, mats[-1:]])
        tip = np.eye(4)
        tip[:3, :3], tip[:3, 3] = frames[-1], points[-1]
        return points, frames, tip

    def tendon_tensions(self):
        """Pull of each tendon, N (>= 0), in the model's tendon order (``routes``)."""
        return -self.data.actuator_force.copy()

    def rack_forces(self, n_actuators):
        """Net pull on each rack, N: its first tendon's minus the one it lets out."""
        forces = np.zeros(n_actuators)
        np.add.at(forces, self._actuator, self.tendon_tensions() * self._sign)
        return forces

    def contacts(self):
        """The wall contacts now, as Contact records."""
        m, d = self.model, self.data
        found = []
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in self._link_of_geom and g2 in self.pm.wall_names:
                link, wall, towards_catheter = self._link_of_geom[g1], self.pm.wall_names[g2], -1.0
            elif g2 in self._link_of_geom and g1 in self.pm.wall_names:
                link, wall, towards_catheter = self._link_of_geom[g2], self.pm.wall_names[g1], 1.0
            else:
                continue
            mujoco.mj_contactForce(m, d, i, self._force)
            found.append(Contact(c.pos.copy(), towards_catheter * c.frame[:3].copy(), float(self._force[0]),
                                 max(0.0, -float(c.dist)), wall, link))
        return found

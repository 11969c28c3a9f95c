"""The physical catheter in its scene, as sim_node runs it; no rclpy.

:class:`PhysicalCatheter` puts together the pieces of this package: the
robot description (the kinematics' own), the physical properties, the
scene's walls (checked for gaps at start), the MuJoCo model and its stepping.
sim_node, the tests and the bench use it alike.
"""

import math
import time
from dataclasses import dataclass

import numpy as np

from catheter_kinematics.model import CatheterModel
from catheter_sim.physics.catheter_model import build_physics_model
from catheter_navigation.access_path import AccessPath
from catheter_sim.physics.engine import CatheterPhysics
from catheter_sim.physics.walls import WallSettings, check_walls, wall_pieces


def access_path(scene, properties):
    """The scene's AccessPath; ValueError if the shaft is too short for the scene's insertion limits."""
    access = AccessPath(scene, properties.shaft_length)
    # at the highest insertion the stage must still push from inside the access vessel
    if scene.insertion_limits[1] > access.highest_insertion() + 1e-9:
        raise ValueError(f'shaft.length: {properties.shaft_length} m reaches insertion '
                         f'{access.highest_insertion():.3f} m, short of the scene\'s {scene.insertion_limits[1]} m '
                         f'(the stage must stay at least {1000 * access.stage_inside:.0f} mm inside the '
                         f'{access.vessel_name})')
    return access


@dataclass
class PhysicsSample:
    """What the physics says after one step: sim_node's outputs, in SI units and catheter_base."""

    tip_pose: np.ndarray          # 4x4
    backbone_points: np.ndarray   # (n, 3) m, base to tip
    backbone_frames: np.ndarray   # (n, 3, 3)
    contacts: list                # engine.Contact
    rack_forces: np.ndarray       # N per actuator: the pull on its rack
    healthy: bool                 # False: the step had to be recovered, or the physics is stuck
    recovery: str                 # why the step was recovered ('' when it was not)
    fault: str                    # why the physics is stuck ('' while it is not): it holds until reset


class PhysicalCatheter:
    """Rack displacements and insertion in; the physical shape, pulls and contacts out.

    Parameters
    ----------
    robot : catheter_kinematics.robot.RobotDescription
        The kinematics' description of the catheter.
    properties : catheter_sim.physics.properties.PhysicalProperties
    scene : catheter_navigation.vessel_map.Scene or None
        None for free space.
    tendons : str
        'inextensible' or 'physical' (see ``build_physics_model``).
    link_length : float or None
        m; None: the properties'.

    Raises ValueError naming the field of a bad scene or a wall with a gap.
    """

    def __init__(self, robot, properties, scene=None, tendons='inextensible', link_length=None):
        self.robot = robot
        self.properties = properties
        self.scene = scene
        self.kinematics = CatheterModel(robot)
        pieces = []
        if scene is not None:
            settings = WallSettings(thickness=properties.wall_thickness)
            pieces = wall_pieces(scene, settings)
            check_walls(scene, pieces, properties.outer_diameter, settings)
        self.pieces = pieces
        self.access = access_path(scene, properties) if scene is not None and scene.access else None
        self.model = build_physics_model(robot, properties, pieces, tendons, link_length, self.access)
        self.engine = CatheterPhysics(self.model, self.kinematics, properties, scene if pieces else None,
                                      self.access)
        self.stepped = 0.0       # s of physics since the last real_time_factor()
        self.spent = 0.0         # s of wall time spent stepping since then

    @property
    def n_links(self):
        return len(self.model.chain.joint_arc)

    def step(self, racks, insertion, duration):
        """Drive the racks (m) and the stage (m), advance ``duration`` s; the PhysicsSample after it.

        Inputs that are not finite are not applied (the last ones hold).
        """
        racks = np.asarray(racks, dtype=float)
        if np.all(np.isfinite(racks)) and math.isfinite(insertion):
            self.engine.set_inputs(racks, insertion)
        start = time.perf_counter()
        before = self.engine.time
        healthy = self.engine.step(duration)
        self.spent += time.perf_counter() - start
        self.stepped += self.engine.time - before
        e = self.engine
        points, frames, tip = e.shape()
        return PhysicsSample(tip, points, frames, e.contacts(), e.rack_forces(self.robot.n_actuators), healthy,
                             e.recovery, e.fault)

    def rack_currents(self, rack_forces):
        """Motor current (A, >= 0) the racks' pulls demand through the pinion."""
        p = self.properties
        return np.abs(np.asarray(rack_forces)) * p.pinion_radius / p.torque_constant

    def present_current(self, demanded):
        """What the servos read (A) for the current ``demanded``: never more than their current limit."""
        return np.minimum(demanded, self.properties.current_limit)

    def real_time_factor(self):
        """Physics seconds per wall-clock second spent stepping, since the last call (nan: none)."""
        factor = self.stepped / self.spent if self.spent > 0 else math.nan
        self.stepped = self.spent = 0.0
        return factor

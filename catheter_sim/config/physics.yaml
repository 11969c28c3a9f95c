# Physical properties of the catheter for sim_node's physics backend (backend: mujoco).
# SI units: m, Pa, N, N/m, s. Each value says where it comes from; "guessed" marks the
# values no source gives, which a lab should measure on its own catheter.
# The geometry (segment lengths, offsets, tendon pitch radii, actuator map, rack travel)
# is not here: it is the robot description that kinematics_node reads, so the physics
# and the kinematics always describe the same catheter.
catheter:
  outer_diameter: 0.002        # 6 Fr body (paper, Sect. II-A)
  inner_diameter: 0.0011       # the guidewire lumen (paper, Sect. II-A)
  tendon_channel_diameter: 0.0002  # eight 200 um channels (paper); subtracted from the section
  density: 1200.0              # kg/m^3, polycarbonate (handbook value)
  youngs_modulus: 2.0e+9       # polycarbonate, as the paper's FEA (Sect. III-B)
  # Share of the solid section's bending stiffness that the laser profile removes, per
  # segment (proximal, distal). The paper: profiles cut EI "by up to 83 %" (0.6 mm deep);
  # 0.2 mm deep on the proximal segment, 0.4 mm on the distal. Its figure gives no numbers
  # we could read for 0.2 and 0.4 mm: guessed along its falling curve.
  stiffness_reduction: [0.6, 0.8]
  friction: 0.1                # wall friction coefficient, catheter on a wet phantom (guessed;
                               # 0.05-0.1 held in MuJoCo trials of this catheter)
  joint_damping_time: 0.01     # s, damping / stiffness of each bending joint and of each tendon
                               # (guessed: no material damping is published; it keeps the bending
                               # quasi-static, as a catheter in blood moves, and the tip from
                               # overshooting into a wall)
tendons:
  # 80 um molybdenum wires (paper, Sect. II-B); E of molybdenum 329 GPa (handbook); about
  # 1.2 m from the catheter tip to the racks (the paper's 1 m catheter plus the Bowden
  # cables of the handle, guessed): E A / L = 329e9 * pi * (40e-6)^2 / 1.2 = 1380 N/m.
  stiffness: 1380.0
  # What tendons: inextensible (sim_node's default) uses: a stiffness at which the
  # stretch is negligible (the bend reaches (dl / r) / (1 + EI / (k L r^2)) of the
  # command: 99.8 % at 1e6 N/m for the distal segment).
  inextensible_stiffness: 1.0e+6
  pretension: 0.2              # N in every tendon at the straight pose (guessed: set at assembly)
shaft:
  # The passive shaft behind the bending section. In a scene with an access vessel (the aorta's
  # left iliac) this much of it is physical: rigid links with wall contact, the unprofiled body's
  # bending stiffness (the catheter section above, no laser profile), pushed at its end by the
  # stage along the access path. It must reach from inside the access vessel to the
  # bending section at the scene's highest insertion. Without an access vessel it is straight on
  # the stage's axis (the introducer sheath holds it) and has no wall contact.
  length: 0.15
  # m: the shaft's links (numerical, guessed: six times the bending section's, as the shaft only has
  # to follow the vessels, and each link's wall contact costs time)
  link_length: 0.03
motor:
  # Motor current from the tendons' pull: torque = (pull of the first tendon - pull of the
  # second) * pinion radius; current = torque / torque constant.
  pinion_radius: 0.005         # m: 0.5 module, 20 teeth (the handle's pinion, paper)
  torque_constant: 0.354       # N m / A: XL330-M288 stall torque 0.52 N m at 1.47 A (ROBOTIS)
  # The servo's Current Limit(38), A: driver_node's current_limit default. A tendon pulls at most
  # current_limit * torque_constant / pinion_radius (70.8 N): a bend that a wall stops stalls the
  # rack there, as the real servo stalls at its current limit, and joint_states effort saturates.
  current_limit: 1.0
simulation:
  timestep: 0.002              # s (1-2 ms held stable with the discrete integrator)
  # m: 7 + 5 links for 70 + 50 mm. Free-space tip within 0.71 mm and 0.81 deg of the constant-
  # curvature model over 20 random bends (5 mm links: 0.55 mm, 0.51 deg) at half the cost (the
  # demo's session from the iliac 2.5x real time in process, against 1.3x with 5 mm links)
  link_length: 0.01
  # Rotor inertia added to each bending joint, kg m^2: numerical, not physical (a 5 mm link's
  # own inertia is about 1e-10). It gives the contacts an effective mass: with the links'
  # own, a wall yields to a tendon's pull and the catheter tunnels through it at rack
  # speeds above 3 mm/s; with it, 50 mm/s hold (penetration <= 1.1 mm). The bending stays
  # quasi-static: the free-space tip error does not change.
  joint_armature: 1.0e-5
  tendon_site_offset: 0.0004   # m either side of a joint (a site at the joint gives no moment)
  wall_thickness: 0.004        # m (1 mm walls leaked in trials, 4 mm held)
  solref: [0.004, 1.0]         # contact time constant (s) and damping ratio, both sides of a pair
  solimp: [0.95, 0.99, 0.0005] # contact impedance: the wall stiffens within 0.5 mm
  # The fastest a tendon's target moves, m/s (about 4 rad/s of bend; numerical, not physical).
  # The servos can drive a rack at 50 mm/s; the links' armature (above) then carries them on
  # into a wall: at 10 mm/s a full bend against the aorta's wall went 3 mm into it, at 3 mm/s
  # it touches at 0.5 N. kinematics_node never asks more than its rack_speed_limit (1 mm/s).
  # A faster rack is followed at this speed: the physical bend lags it by up to 0.1 s.
  max_tendon_speed: 0.003
  # m: the catheter's surface (its centreline plus the radius) this far beyond a lumen wall means
  # the step failed; it is recovered (the last good shape, at rest, the tendons relaxed to it).
  escape_depth: 0.001

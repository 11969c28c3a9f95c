# The ring course of the paper's navigation experiment (Sect. IV-B): three
# rings 10 cm apart; the outer two are 15 cm tall, on the catheter's axis;
# the middle one is 3 cm lower and 2.5 cm off the centreline. The handle
# sits on a linear stage that advances the catheter along the course, so the
# tip must bend out of plane (a C-shaped bend) to thread the middle ring.
#
# Frame catheter_base, metres: z along the straight catheter (the stage's
# direction), x up, y to the side. Ring openings are our choice (the paper
# gives none): 12 mm inner radius for a 2 mm catheter.
# The catheter behind the bending segments stays straight on the stage axis
# (no follow-the-leader shaft), so a ring counts as passed when the tip
# crosses its plane inside the opening. On the physics backend (sim_node
# backend: mujoco) the rings are solid (2 mm thick annuli the catheter hits)
# and a ring counts only while no contact penetrates more than 1 mm.
name: rings
description: Ring course, 3 rings 10 cm apart, the middle one 3 cm lower and 2.5 cm aside
heading_tolerance_deg: 20.0
insertion_limits: [0.0, 0.30]
rings:
  - {name: ring_1, center: [0.0, 0.0, 0.15], normal: [0, 0, 1], inner_radius: 0.012, outer_radius: 0.016}
  - {name: ring_2, center: [-0.030, 0.025, 0.25], normal: [0, 0, 1], inner_radius: 0.012, outer_radius: 0.016}
  - {name: ring_3, center: [0.0, 0.0, 0.35], normal: [0, 0, 1], inner_radius: 0.012, outer_radius: 0.016}

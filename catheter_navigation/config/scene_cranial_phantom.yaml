# cranial_phantom (its old name: aorta): a bench phantom of the paper's in-vitro task (Sect. IV-C), with its
# branches angled cranially as no patient's are: the catheter, advanced up
# the aorta on the linear stage, must enter the left and right renal
# arteries, the superior mesenteric artery (SMA) and the inferior mesenteric
# artery (IMA). Real visceral branches leave the aorta pointing caudally
# (the bundled scene aaa models them); here each leaves at the paper's
# literature angle measured from the wrong side (the way the catheter
# advances), which a catheter coming up from the groin can turn into.
#
# Frame catheter_base, metres, right-handed (LPS): z along the straight
# catheter = the aorta's axis, cranial; x towards the patient's left, y
# posterior (anterior is -y). The catheter base sits at the iliac
# bifurcation: insertion is the bending section's base up the aorta from
# there (negative: down the iliac it comes up).
# Angles are distal_angle_deg, between the branch and the aorta below its
# ostium: 180 deg less the paper's literature values (renal 64.1 deg, SMA
# 51.5 deg), which this phantom measures from above; the iliacs leave at
# 40.5 deg from the aorta's axis below the bifurcation. Heights, radii and
# lengths are our choice, within adult anatomy (aorta 20 mm wide, renals
# and SMA 6-7 mm wide, 8 cm of each modelled; the renals 95-115 mm above the
# bifurcation, the SMA above them; the IMA, 5 mm wide, 45 mm above the
# bifurcation, anterior and a little to the left, 135 deg from the aorta
# below it). The left renal is the higher one: the catheter comes
# up the left iliac, and its bending section, its base still in the iliac's
# bend while the tip is under 110 mm, cannot lean the tip onto the left wall
# lower down (both bends at their limits leave it 3-5 mm short).
# On the kinematic backend nothing touches the walls: a branch counts as
# entered when the tip is inside its lumen, past the ostium, heading along
# its axis within heading_tolerance_deg, and in free space a 12 cm bending
# section that turns 50-65 deg enters 4-6 cm past the ostium, its backbone
# through the wall. On the physics backend (sim_node backend: mujoco) this
# file also gives the walls (4 mm thick, the ostia open) and a target counts
# only while no backbone point is more than 1 mm into a wall.
name: cranial_phantom
description: Bench phantom of the abdominal aorta, its renals, SMA and IMA angled cranially (no patient's are)
heading_tolerance_deg: 20.0
# The stage's travel: from 90 mm down the iliac (so that the distal
# segment's base can start 70 mm under the IMA's ostium and slide up to it)
# to where the tip, straight, is past the aorta's upper end (the physical
# shaft reaches that far).
# On the physics backend the catheter comes up the left iliac artery (its
# shaft physical, pushed by the stage along the iliac's axis), as in the
# paper's phantom; the kinematic backend has no walls and ignores it.
insertion_limits: [-0.09, 0.13]
access: left_iliac
vessels:
  - {name: aorta, start: [0.0, 0.0, 0.0], end: [0.0, 0.0, 0.22], radius: 0.010}
branches:
  - {name: left_renal, parent: aorta, height: 0.115, azimuth_deg: 0.0, distal_angle_deg: 115.9,
     radius: 0.003, length: 0.080, target: true}
  - {name: right_renal, parent: aorta, height: 0.095, azimuth_deg: 180.0, distal_angle_deg: 115.9,
     radius: 0.003, length: 0.080, target: true}
  - {name: superior_mesenteric, parent: aorta, height: 0.125, azimuth_deg: -90.0, distal_angle_deg: 128.5,
     radius: 0.0035, length: 0.080, target: true}
  - {name: inferior_mesenteric, parent: aorta, height: 0.045, azimuth_deg: -70.0, distal_angle_deg: 135.0,
     radius: 0.0025, length: 0.060, target: true}
  # The iliac arteries leave the bifurcation downwards (40.5 deg from the
  # aorta's axis below it); the catheter comes up the left one (access above), 10 cm of it
  # modelled (the stage's lowest insertion is 9 cm down it).
  - {name: left_iliac, parent: aorta, height: 0.0, azimuth_deg: 0.0, distal_angle_deg: 40.5,
     radius: 0.005, length: 0.10, target: false}
  - {name: right_iliac, parent: aorta, height: 0.0, azimuth_deg: 180.0, distal_angle_deg: 40.5,
     radius: 0.005, length: 0.10, target: false}

# Single peg-in-the-hole: McCarragher & Asada, §2 (Fig. 2, places list (2)) and §4.2
# (Table 1: r1 = 1.0 cm, r2 = 1.5 cm; the example configuration x = y = 2.0 cm, alpha = 10°).
#
# The paper's figures are not in the text; this geometry is a reconstruction.
# Assumptions, each a choice the text leaves open:
#  - Frames as in the paper: x to the right, y DOWN (event 2 moves "downward in the positive
#    y-direction"), alpha positive clockwise on screen (positive alpha lowers the right side).
#  - Frame b sits at the middle of the peg's top face. The peg is 2 r1 = 2.0 cm wide and
#    2 r2 = 3.0 cm long, so its bottom corners are b = (r1, 2 r2) and c = (-r1, 2 r2): the
#    positions that rows (23), (25), (32) and (36) of the paper imply.
#  - e is the peg's right side (it contains b; its normal is along x_b, as in row (22)),
#    f its bottom (normal along y_b, as in rows (24)/(35)). The top is g, the left side h,
#    the top corners a (left) and d (right): the paper does not name them.
#  - The hole is 2.2 cm wide (clearance 2 mm: the paper gives none for this example) and
#    4.0 cm deep. Fixture corner 1 is the hole's right top corner, 2 its left top corner;
#    5 is the top surface right of the hole, 6 the hole's right wall, 7 its left wall,
#    8 the top surface left of the hole, 9 its bottom.
#  - The top surface lies at y = 2 + sin(10°) + 3 cos(10°) = 5.12807144 cm, so that Table 1's
#    configuration (2.0, 2.0, 10°) is exactly the paper's first state {b-5}: corner b resting
#    on surface 5, the peg tilted, its lower-left part over the hole.
#  - The paper's trajectory t11, t19, t15 is then the classic tilted insertion: slide left
#    until b reaches corner 1 ({b-5, 1-e}: corner on corner, the right side about to ride
#    over the edge), drop over the edge ({1-e}), rotate upright against the right wall
#    ({1-e, b-6}: flush). The unwanted alternative t17, {1-e, c-7}, is the two-point wedge
#    of Fig. 2's marking (5).
#  - Mass, friction and damage limit are not in the paper: a 100 g aluminium peg, mu = 0.2,
#    50 N.
deca_task: 1
name: single_peg
description: >
  Single peg-in-the-hole of McCarragher & Asada §2 and §4.2 (Table 1), reconstructed.
units: {length: cm, angle: deg, force: N, mass: kg}
view: {y_axis: down}

workpiece:                      # frame b; outlines have positive signed area in x-y
  mass: 0.1
  polygons:
    - outline:
        - {vertex: a, at: [-1.0, 0.0], surface: g}   # surface g: a -> d (top)
        - {vertex: d, at: [1.0, 0.0], surface: e}    # surface e: d -> b (right side)
        - {vertex: b, at: [1.0, 3.0], surface: f}    # surface f: b -> c (bottom)
        - {vertex: c, at: [-1.0, 3.0], surface: h}   # surface h: c -> a (left side)

fixture:                        # frame a
  polygons:
    - outline:
        - {vertex: 12, at: [-9.0, 5.12807144], surface: 8}   # 8: top, left of the hole
        - {vertex: 2, at: [-0.2, 5.12807144], surface: 7}    # 7: hole's left wall
        - {vertex: 3, at: [-0.2, 9.12807144], surface: 9}    # 9: hole's bottom
        - {vertex: 4, at: [2.0, 9.12807144], surface: 6}     # 6: hole's right wall
        - {vertex: 1, at: [2.0, 5.12807144], surface: 5}     # 5: top, right of the hole
        - {vertex: 11, at: [11.0, 5.12807144], surface: 10}   # 10: outer right side
        - {vertex: 13, at: [11.0, 11.12807144], surface: 15}  # 15: underside
        - {vertex: 14, at: [-9.0, 11.12807144], surface: 16} # 16: outer left side

contact:
  friction: 0.2                 # Coulomb coefficient, peg on fixture (assumed)
  damage_force: 50              # N: a contact force above this damages the part (assumed)
  force_bound: true             # cap the approach by the predicted landing force too: for a
  #                               0.1 kg part the wrist's damping and spring over the robot's
  #                               3 ms reaction, not the part's momentum, make most of it

lever: auto                     # l of eq. (21): farthest vertex from frame b's origin

initial:
  pose: [2.0, 2.0, 10.0]        # Table 1: x = y = 2.0 cm, alpha = 10°, in state {b-5}
  uncertainty: [0.1, 0.05, 2.0] # ± half-widths (cm, cm, deg)

calibration: [0.2, 0.2, 1.0]     # ± fixture vs the robot's belief (cm, cm, deg)

goal:                           # end of the paper's example: flush against the right wall
  marking: [1-e, b-6]
  pose: [1.0, 3.628, 0.0]       # peg upright, b 1.5 cm inside the hole
  tolerance: [0.02, 1.4, 0.5]   # ± (cm, cm, deg)

compile:
  region: {x: [-1.5, 4.5], y: [1.0, 6.5], alpha: [-20.0, 30.0]}
  grid: [32, 32, 32]            # 1.9 mm, 1.7 mm, 1.6 deg: at 24^3 (2.6 mm, 2.3 mm, 2.2 deg)
  #                               the states met at the hole's mouth ({b-6}, {1-f}, {1-e})
  #                               fell back to the nearest node's command and the wrench-
  #                               monitored runs at 150 cm/s bounced there (53/60, 60/60 at 32^3)

net:
  mode: check                   # list the paper's places (2) to check them, not to restrict
  places: [b-5, 1-e, b-6, 2-e, c-5, 2-f, c-7]

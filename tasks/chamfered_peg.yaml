# A 20 x 40 mm peg into a 21 mm hole whose mouth has 3 mm x 45 degree chamfers, seated flush
# on the hole's bottom.
#
# Not from the paper: the gallery of issue 13 (item 6). Choices, each stated:
#  - Units and frames as tasks/tight_peg.yaml: mm and degrees, x to the right, y DOWN,
#    alpha positive clockwise on screen (positive alpha lowers the right side). Frame b at
#    the middle of the peg's top face; a top left, d top right, b bottom right, c bottom
#    left; g the top, e the right side, f the bottom, h the left side.
#  - The hole is centred on x = 0: walls at x = -10.5 and +10.5 (0.5 mm clearance per side),
#    the top surface at y = 50, the chamfers from (-/+13.5, 50) down to (-/+10.5, 53)
#    (3 mm wide and 3 mm deep: 45 degrees), the bottom at y = 83 (30 mm of straight wall
#    below the chamfers). Fixture corner 1 is where the right chamfer meets the top surface,
#    21 where it meets the right wall; 2 and 20 the same on the left. Surfaces: 5 top right
#    of the hole, 23 the right chamfer, 6 the right wall, 9 the bottom, 7 the left wall,
#    22 the left chamfer, 8 top left of the hole. 3 and 4, the bottom corners, are reflex.
#  - Goal: upright, centred, seated on the bottom, {b-9, c-9}. The x tolerance is the
#    clearance (+-0.5 mm): anywhere across the bottom counts as seated (the judge accepts
#    extra wall contacts inside it); y 0.05 mm, alpha 0.5 degrees.
#  - Start: at the hole, landed on the chamfer: tilted 2 degrees (right side low), corner b
#    resting on the right chamfer's midpoint (12, 51.5), {b-23}, as the single peg starts
#    in {b-5}. The uncertainty (+-1 mm, +-0.5 mm, +-2 degrees) is drawn and put back on
#    that contact (runtime/run.py), so b lands anywhere on the middle 2 mm of the chamfer.
#    Why not from free space above the mouth: with a start 5 mm above the mouth and +-1.5 mm
#    of x uncertainty the planner's most robust first contact is corner 2 (the left
#    chamfer's top edge) under the peg's bottom, {2-f}, reached by moving down and left;
#    in 5 of 10 trials at 10 cm/s contact was then lost at the mouth and the part left the
#    region in the no-contact state, outside the no-contact table's support (see the
#    gallery report). Starting landed on the chamfer is the chamfer's job.
#  - Region: x within +-8 mm and alpha within +-8 degrees around the hole's axis, y from
#    16 mm above the start down to the seat; the grid is finer along y, the long axis.
#  - Mass, friction and damage limit as the single peg's (assumed there).
deca_task: 1
name: chamfered_peg
description: >
  A 20 x 40 mm peg into a 21 mm hole with 3 mm x 45 deg chamfers, seated on the bottom
  (issue 13's gallery).
units: {length: mm, angle: deg, force: N, mass: kg}
view: {y_axis: down}

workpiece:
  mass: 0.1
  polygons:
    - outline:
        - {vertex: a, at: [-10.0, 0.0], surface: g}   # g: top, a -> d
        - {vertex: d, at: [10.0, 0.0], surface: e}    # e: right side, d -> b
        - {vertex: b, at: [10.0, 40.0], surface: f}   # f: bottom, b -> c
        - {vertex: c, at: [-10.0, 40.0], surface: h}  # h: left side, c -> a

fixture:
  polygons:
    - outline:
        - {vertex: 12, at: [-90.0, 50.0], surface: 8}    # 8: top, left of the hole
        - {vertex: 2, at: [-13.5, 50.0], surface: 22}    # 22: left chamfer (45 deg)
        - {vertex: 20, at: [-10.5, 53.0], surface: 7}    # 7: hole's left wall
        - {vertex: 3, at: [-10.5, 83.0], surface: 9}     # 9: hole's bottom
        - {vertex: 4, at: [10.5, 83.0], surface: 6}      # 6: hole's right wall
        - {vertex: 21, at: [10.5, 53.0], surface: 23}    # 23: right chamfer (45 deg)
        - {vertex: 1, at: [13.5, 50.0], surface: 5}      # 5: top, right of the hole
        - {vertex: 11, at: [110.0, 50.0], surface: 10}   # 10: outer right side
        - {vertex: 13, at: [110.0, 110.0], surface: 15}  # 15: underside
        - {vertex: 14, at: [-90.0, 110.0], surface: 16}  # 16: outer left side

contact:
  friction: 0.2
  damage_force: 50
  force_bound: true             # cap landings by their predicted force too (impact,
  #                               wrist squeeze, friction: compiler/synthesis/wedge.py)

initial:
  pose: [3.4020716, 11.17537195, 2.0]   # b on the right chamfer's midpoint, {b-23}
  uncertainty: [1.0, 0.5, 2.0]

goal:                            # seated on the bottom, centred between the walls
  marking: [b-9, c-9]
  pose: [0.0, 43.0, 0.0]
  tolerance: [0.5, 0.05, 0.5]

compile:
  region: {x: [-8.0, 8.0], y: [-5.0, 46.0], alpha: [-8.0, 8.0]}
  grid: [16, 32, 16]

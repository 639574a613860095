# The single peg in a tight hole: a 20 mm peg into a 20.04 mm hole, 0.02 mm clearance per
# side, seated flush on the hole's bottom.
#
# Not from the paper: the second task of issue 13, where the state search never found the
# seated state although the task file gives its pose. Choices, each stated:
#  - The peg and the frames are tasks/single_peg.yaml's, in mm: x to the right, y DOWN,
#    alpha positive clockwise on screen; frame b at the middle of the peg's top face; a top
#    left, d top right, b bottom right, c bottom left; e the right side, f the bottom, g the
#    top, h the left side.
#  - The hole is 20.04 mm wide and 40 mm deep, its right wall at x = 20 mm as in the single
#    peg (hole 1 mm per side there). Fixture corner 1 is the hole's right top corner, 2 its
#    left top corner; 5 is the top surface right of the hole, 6 the hole's right wall, 7 its
#    left wall, 8 the top surface left of the hole, 9 its bottom; 3 and 4, the bottom
#    corners, are reflex.
#  - Goal: upright, centred, seated on the bottom: {b-9, c-9}, 0.02 mm from either wall.
#    The peg fits in the hole only within about 0.08 degrees of upright.
#  - Start: the single peg's Table 1 configuration, corner b on surface 5, tilted 10 degrees.
#  - Mass, friction and damage limit as the single peg's (assumed there).
deca_task: 1
name: tight_peg
description: >
  A 20 mm peg into a 20.04 mm hole (0.02 mm per side), seated on the bottom (issue 13).
units: {length: mm, angle: deg, force: N, mass: kg}
view: {y_axis: down}

workpiece:
  mass: 0.1
  polygons:
    - outline:
        - {vertex: a, at: [-10.0, 0.0], surface: g}   # g: top, a -> d
        - {vertex: d, at: [10.0, 0.0], surface: e}    # e: right side, d -> b
        - {vertex: b, at: [10.0, 30.0], surface: f}   # f: bottom, b -> c
        - {vertex: c, at: [-10.0, 30.0], surface: h}  # h: left side, c -> a

fixture:
  polygons:
    - outline:
        - {vertex: 12, at: [-90.0, 51.2807144], surface: 8}   # 8: top, left of the hole
        - {vertex: 2, at: [-0.04, 51.2807144], surface: 7}    # 7: hole's left wall
        - {vertex: 3, at: [-0.04, 91.2807144], surface: 9}    # 9: hole's bottom
        - {vertex: 4, at: [20.0, 91.2807144], surface: 6}     # 6: hole's right wall
        - {vertex: 1, at: [20.0, 51.2807144], surface: 5}     # 5: top, right of the hole
        - {vertex: 11, at: [110.0, 51.2807144], surface: 10}  # 10: outer right side
        - {vertex: 13, at: [110.0, 111.2807144], surface: 15} # 15: underside
        - {vertex: 14, at: [-90.0, 111.2807144], surface: 16} # 16: outer left side

contact:
  friction: 0.2
  damage_force: 50
  force_bound: true             # cap landings by their predicted force too (impact,
  #                               wrist squeeze, friction: compiler/synthesis/wedge.py)

initial:
  pose: [20.0, 20.0, 10.0]       # Table 1's configuration in mm: b on surface 5
  uncertainty: [1.0, 0.5, 2.0]

goal:                            # seated, anywhere between the walls
  marking: [b-9, c-9]
  pose: [9.98, 61.2807144, 0.0]
  tolerance: [0.03, 0.05, 0.5]   # x: the 0.02 mm clearance plus the simulation's contact
                                 #   overlap (a seated peg against a wall sits 0.0208 mm
                                 #   off centre)

compile:
  region: {x: [-15.0, 45.0], y: [10.0, 65.0], alpha: [-20.0, 30.0]}
  grid: [24, 24, 24]

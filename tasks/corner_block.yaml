# A 30 x 20 mm block pushed flush into a floor-wall corner: the goal touches both surfaces
# along whole edges, four contact pairs at once.
#
# Not from the paper: the first task of issue 13 ("any planar task a user writes"), where a
# net of single-pair transitions could not reach the goal. Choices, each stated:
#  - Frames: x to the right, y UP (the default), alpha counter-clockwise. The fixture is an
#    L: a floor (surface 12, top at y = 0) and a wall on the left (surface 13, its face at
#    x = 0). Their meeting point, fixture vertex 2 at the origin, is a concave (reflex)
#    corner: it is not a candidate pair, the pairs of the block's corner a on 12 and on 13
#    describe it.
#  - Frame b is the block's centre; a is its lower-left corner, b lower-right, c upper-right,
#    d upper-left; e the bottom, f the right side, g the top, h the left side.
#  - Goal: the block in the corner, bottom flush on the floor and left side flush on the
#    wall: {a-12, b-12, a-13, d-13}. Every state with three of those four pairs is
#    unrealizable (flush on one surface fixes alpha = 0, and then the other side is flush
#    too), so the goal is entered by a multi-pair event: flush on the floor, sliding left,
#    the left side lands on the wall and gains a-13 and d-13 at once.
#  - It starts 5 mm above the floor and 20 mm right of the wall, tilted 5 degrees.
#  - Mass 0.05 kg (aluminium, 30 x 20 x 30 mm), friction 0.3, damage limit 50 N: assumed.
deca_task: 1
name: corner_block
description: >
  A 30 x 20 mm block pushed flush into a floor-wall corner (issue 13's first task).
units: {length: mm, angle: deg, force: N, mass: kg}

workpiece:
  mass: 0.05
  polygons:
    - outline:
        - {vertex: a, at: [-15.0, -10.0], surface: e}   # e: bottom, a -> b
        - {vertex: b, at: [15.0, -10.0], surface: f}    # f: right side, b -> c
        - {vertex: c, at: [15.0, 10.0], surface: g}     # g: top, c -> d
        - {vertex: d, at: [-15.0, 10.0], surface: h}    # h: left side, d -> a

fixture:
  polygons:
    - outline:
        - {vertex: 5, at: [-20.0, -20.0], surface: 10}  # 10: underside
        - {vertex: 6, at: [80.0, -20.0], surface: 11}   # 11: the floor's right end
        - {vertex: 1, at: [80.0, 0.0], surface: 12}     # 12: the floor (top, y = 0)
        - {vertex: 2, at: [0.0, 0.0], surface: 13}      # 13: the wall's face (x = 0); 2 is reflex
        - {vertex: 3, at: [0.0, 50.0], surface: 14}     # 14: the wall's top
        - {vertex: 4, at: [-20.0, 50.0], surface: 15}   # 15: the wall's back

contact:
  friction: 0.3
  damage_force: 50
  force_bound: true             # cap landings by their predicted force too (impact,
  #                               wrist squeeze, friction: compiler/synthesis/wedge.py)

initial:
  pose: [35.0, 16.5, 5.0]        # 5 mm above the floor (lowest corner), 20 mm from the wall
  uncertainty: [1.0, 0.5, 2.0]

goal:                            # flush on the floor and on the wall
  marking: [a-12, b-12, a-13, d-13]
  pose: [15.0, 10.0, 0.0]
  tolerance: [0.05, 0.05, 0.5]

compile:
  region: {x: [10.0, 60.0], y: [5.0, 35.0], alpha: [-20.0, 20.0]}
  grid: [16, 16, 16]

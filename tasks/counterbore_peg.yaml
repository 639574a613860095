# A shouldered peg (a 10 x 20 mm shaft under a 20 x 10 mm head) into a counterbored hole:
# the shaft into an 11 mm bore, the head into a 21 mm, 12 mm deep counterbore, seated with
# the head's shoulder flush on the counterbore's floor. Two fits in one insertion.
#
# Not from the paper: a part and a hole with two diameters, as a cap screw in a counterbore.
# Choices, each stated:
#  - Units and frames as tasks/l_bracket.yaml: mm and degrees, x to the right, y DOWN,
#    alpha positive clockwise on screen (positive alpha lowers the head's right side).
#  - The peg is ONE simple, non-convex polygon (the format splits it into convex pieces
#    itself): the head x -10 to 10, y 0 to 10; the shaft x -5 to 5, y 10 to 30. Frame b: the
#    middle of the head's top face (the grip), on the shaft's axis. Vertices: a top left,
#    d top right, b the head's right lower corner, k and l the shaft's roots (right, left:
#    the shoulder's inner corners, reflex, hence not candidate pairs), p the shaft's tip
#    right, r its tip left, c the head's left lower corner. Surfaces: g the top, e the
#    head's right side, f the shoulder right of the shaft, n the shaft's right side, o its
#    tip, s its left side, m the shoulder left of the shaft, h the head's left side.
#  - The hole, centred on x = 0 in a fixture whose top is at y = 50: a counterbore 21 mm
#    wide (x -10.5 to 10.5) and 12 mm deep (its floor at y = 62), then a bore 11 mm wide
#    (x -5.5 to 5.5) down to y = 87: 0.5 mm clearance per side in both. All edges sharp.
#    Seated, the head's top is 2 mm below the fixture's top (not flush: a flush top would
#    put the head's top corners level with the counterbore's mouth) and the shaft's tip
#    5 mm above the bore's bottom: the shoulder, not the tip, seats the part. Fixture
#    corners: 1 and 2 the counterbore's mouth (right, left), 22 and 21 the bore's mouth on
#    the counterbore's floor (right, left); 3, 4 (the counterbore's bottom corners) and 23,
#    24 (the bore's) are reflex. Surfaces: 5 the top right of the hole, 6 the counterbore's
#    right wall, 18 its floor right of the bore, 20 the bore's right wall, 9 the bore's
#    bottom, 19 its left wall, 17 the counterbore's floor left of the bore, 7 its left
#    wall, 8 the top left of the hole.
#  - Goal: the shoulder flush on the counterbore's floor on both sides, {b-18, c-17, 22-f,
#    21-m}: the head's two lower corners on the floor and the bore's two mouth corners
#    under the shoulder (entered by a multi-pair event, as tasks/corner_block.yaml's).
#    Centred (x = 0); the x tolerance 0.51 mm is the clearance (0.5 mm) plus 0.01 mm for
#    the simulation's contact overlap against a wall, as in tasks/tight_peg.yaml; y 0.05 mm,
#    alpha 0.5 degrees.
#  - Start: above the hole, the shaft's tip 5 mm above the fixture's top, upright;
#    uncertainty +-0.3 mm in x (less than the clearance: no chamfers), +-0.5 mm in y,
#    +-1 degree, as tasks/l_bracket.yaml.
#  - Region: x and alpha within +-6 mm / +-6 degrees of the hole's axis, y from 7 mm above
#    the start down to 2 mm below the seat; the grid is finer along y, the long axis
#    (tasks/l_bracket.yaml's grid).
#  - Mass 0.05 kg, friction 0.3, damage limit 50 N: as tasks/l_bracket.yaml's (assumed).
deca_task: 1
name: counterbore_peg
description: >
  A shouldered peg (shaft and head, one non-convex polygon) into a counterbored hole, the
  shoulder seated on the counterbore's floor.
units: {length: mm, angle: deg, force: N, mass: kg}
view: {y_axis: down}

workpiece:
  mass: 0.05
  polygons:
    - outline:
        - {vertex: a, at: [-10.0, 0.0], surface: g}    # g: top, a -> d
        - {vertex: d, at: [10.0, 0.0], surface: e}     # e: head's right side, d -> b
        - {vertex: b, at: [10.0, 10.0], surface: f}    # f: shoulder right, b -> k
        - {vertex: k, at: [5.0, 10.0], surface: n}     # n: shaft's right side, k -> p (k reflex)
        - {vertex: p, at: [5.0, 30.0], surface: o}     # o: shaft's tip, p -> r
        - {vertex: r, at: [-5.0, 30.0], surface: s}    # s: shaft's left side, r -> l
        - {vertex: l, at: [-5.0, 10.0], surface: m}    # m: shoulder left, l -> c (l reflex)
        - {vertex: c, at: [-10.0, 10.0], surface: h}   # h: head's left side, c -> a

fixture:
  polygons:
    - outline:
        - {vertex: 12, at: [-80.0, 50.0], surface: 8}    # 8: top, left of the hole
        - {vertex: 2, at: [-10.5, 50.0], surface: 7}    # 7: counterbore's left wall
        - {vertex: 3, at: [-10.5, 62.0], surface: 17}   # 17: counterbore's floor, left (3 reflex)
        - {vertex: 21, at: [-5.5, 62.0], surface: 19}   # 19: bore's left wall
        - {vertex: 23, at: [-5.5, 87.0], surface: 9}    # 9: bore's bottom (23 reflex)
        - {vertex: 24, at: [5.5, 87.0], surface: 20}    # 20: bore's right wall (24 reflex)
        - {vertex: 22, at: [5.5, 62.0], surface: 18}    # 18: counterbore's floor, right
        - {vertex: 4, at: [10.5, 62.0], surface: 6}     # 6: counterbore's right wall (4 reflex)
        - {vertex: 1, at: [10.5, 50.0], surface: 5}     # 5: top, right of the hole
        - {vertex: 11, at: [80.0, 50.0], surface: 10}   # 10: outer right side
        - {vertex: 13, at: [80.0, 110.0], surface: 15}  # 15: underside
        - {vertex: 14, at: [-80.0, 110.0], surface: 16} # 16: outer left side

contact:
  friction: 0.3
  damage_force: 50

initial:
  pose: [0.0, 15.0, 0.0]         # shaft's tip 5 mm above the fixture's top, over the hole
  uncertainty: [0.3, 0.5, 1.0]

goal:                            # shoulder flush on the counterbore's floor, both sides
  marking: [b-18, c-17, 22-f, 21-m]
  pose: [0.0, 52.0, 0.0]
  tolerance: [0.51, 0.05, 0.5]

compile:
  region: {x: [-6.0, 6.0], y: [8.0, 54.0], alpha: [-6.0, 6.0]}
  grid: [16, 32, 16]

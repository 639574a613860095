# A socket (a 31 x 25 mm cap with a 21 mm wide, 15 mm deep cavity: an upside-down U)
# lowered over a 20 mm post standing on the fixture, until the cavity's ceiling bottoms
# out on the post's top.
#
# Not from the paper: the part, not the fixture, has the cavity. Choices, each stated:
#  - Units and frames as tasks/l_bracket.yaml: mm and degrees, x to the right, y DOWN,
#    alpha positive clockwise on screen (positive alpha lowers the socket's right leg).
#  - The socket is ONE simple, non-convex polygon (the format splits it into convex pieces
#    itself, as it does tasks/dual_peg.yaml's casing): outside x -15.5 to 15.5, y 0 to 25;
#    the cavity x -10.5 to 10.5, from y = 10 (its ceiling) down to the open end at y = 25,
#    so each leg is 5 mm thick and the crown 10 mm. Frame b: the middle of the crown's top
#    face (the grip). Vertices: a top left, d top right, b the right leg's outer tip, p its
#    inner tip, k and l the cavity's ceiling corners (right, left: reflex, hence not
#    candidate pairs), r the left leg's inner tip, c its outer tip. Surfaces: g the top,
#    e the right outer side, f the right leg's end, n the cavity's right wall, m its
#    ceiling, s its left wall, o the left leg's end, h the left outer side.
#  - The post is 20 mm wide (0.5 mm clearance per side in the cavity), x -10 to 10, and
#    stands 20 mm tall on a floor at y = 60 (its top at y = 40), with sharp corners. It is
#    5 mm taller than the cavity is deep, so the seated socket's legs stay 5 mm off the
#    floor: the post's top, not the floor, seats the part (a cap pushed on until it
#    bottoms out). Fixture corner 1 is the post's right top corner, 2 its left top corner;
#    9 the post's top, 6 its right side, 7 its left side, 5 the floor right of the post,
#    8 the floor left of it; 3 and 4, the post's feet, are reflex.
#  - Goal: bottomed out, {1-m, 2-m}: both top corners of the post on the cavity's ceiling,
#    centred (x = 0). The x tolerance 0.51 mm is the clearance (0.5 mm: wherever the post
#    sits across the cavity) plus 0.01 mm for the simulation's contact overlap, as in
#    tasks/tight_peg.yaml (with exactly 0.5 mm, a socket bottomed out against the post's
#    side sat at x = -0.502 mm, outside the box, in a state outside the net: a dead end);
#    y 0.05 mm, alpha 0.5 degrees.
#  - Start: above the post, the legs' ends 5 mm above the post's top, upright; uncertainty
#    +-0.3 mm in x (less than the clearance: neither the post nor the cavity is chamfered),
#    +-0.5 mm in y, +-1 degree, as tasks/l_bracket.yaml.
#  - Region: x and alpha within +-6 mm / +-6 degrees of the post's axis, y from 7 mm above
#    the start down to 2 mm below the seat; the grid is finer along y, the long axis
#    (tasks/l_bracket.yaml's grid).
#  - Mass 0.05 kg, friction 0.3, damage limit 50 N: as tasks/l_bracket.yaml's (assumed).
deca_task: 1
name: socket_post
description: >
  A socket (an upside-down U, one non-convex polygon) lowered over a post until its cavity
  bottoms out on the post's top.
units: {length: mm, angle: deg, force: N, mass: kg}
view: {y_axis: down}

workpiece:
  mass: 0.05
  polygons:
    - outline:
        - {vertex: a, at: [-15.5, 0.0], surface: g}    # g: top, a -> d
        - {vertex: d, at: [15.5, 0.0], surface: e}     # e: right outer side, d -> b
        - {vertex: b, at: [15.5, 25.0], surface: f}    # f: right leg's end, b -> p
        - {vertex: p, at: [10.5, 25.0], surface: n}    # n: cavity's right wall, p -> k
        - {vertex: k, at: [10.5, 10.0], surface: m}    # m: cavity's ceiling, k -> l (k reflex)
        - {vertex: l, at: [-10.5, 10.0], surface: s}   # s: cavity's left wall, l -> r (l reflex)
        - {vertex: r, at: [-10.5, 25.0], surface: o}   # o: left leg's end, r -> c
        - {vertex: c, at: [-15.5, 25.0], surface: h}   # h: left outer side, c -> a

fixture:
  polygons:
    - outline:
        - {vertex: 12, at: [-80.0, 60.0], surface: 8}    # 8: floor, left of the post
        - {vertex: 3, at: [-10.0, 60.0], surface: 7}    # 7: post's left side (3 reflex)
        - {vertex: 2, at: [-10.0, 40.0], surface: 9}    # 9: post's top
        - {vertex: 1, at: [10.0, 40.0], surface: 6}     # 6: post's right side
        - {vertex: 4, at: [10.0, 60.0], surface: 5}     # 5: floor, right of the post (4 reflex)
        - {vertex: 11, at: [80.0, 60.0], surface: 10}   # 10: outer right side
        - {vertex: 13, at: [80.0, 100.0], surface: 15}  # 15: underside
        - {vertex: 14, at: [-80.0, 100.0], surface: 16} # 16: outer left side

contact:
  friction: 0.3
  damage_force: 50
  force_bound: true             # cap landings by their predicted force too (impact,
  #                               wrist squeeze, friction: compiler/synthesis/wedge.py)

initial:
  pose: [0.0, 10.0, 0.0]         # legs' ends 5 mm above the post's top, over the post
  uncertainty: [0.3, 0.5, 1.0]

goal:                            # cavity's ceiling on the post's top, legs off the floor
  marking: [1-m, 2-m]
  pose: [0.0, 30.0, 0.0]
  tolerance: [0.51, 0.05, 0.5]

compile:
  region: {x: [-6.0, 6.0], y: [3.0, 32.0], alpha: [-6.0, 6.0]}
  grid: [16, 32, 16]

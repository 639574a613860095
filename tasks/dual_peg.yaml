# Dual peg-in-the-hole: McCarragher & Asada §5 (Fig. 9, Table 2, Table 3).
# Table 2: r1 = 1.14 cm, r2 = 2.40 cm, r3 = 9.72 cm, relative angle 10-40° (nominal 30°);
# clearance 0.8 mm; unchamfered legs and holes; an aluminium casing into an aluminium block.
#
# The paper's figures are not in the text; this geometry is a reconstruction.
# Assumptions, each a choice the text leaves open:
#  - Frames as in the paper: x to the right, y DOWN (the first command, eq. (38), is a pure
#    positive y-velocity toward the fixture), alpha positive clockwise on screen.
#  - The casing is a Π: a body 12.0 cm long and 1.5 cm high (the height is not given), with
#    two legs 2 r1 = 2.28 cm wide and r2 = 2.40 cm long whose centres are r3 = 9.72 cm apart;
#    each leg's outer side is flush with the end of the body. Frame b is at the middle of
#    the body's top face (the robot's grip).
#  - Labels from Table 3: a, b are leg 1's tip corners (a outer/right, b inner/left), c, d
#    leg 2's (c inner/right, d outer/left); e is leg 1's outer side, f its inner side, h
#    leg 2's inner side, g its outer side. The paper does not name the other features:
#    i, j top corners, k, l the inner roots of the legs, m top, n and p the leg tips,
#    o the underside between the legs.
#  - The block has two holes 2 r1 + 0.08 = 2.36 cm wide (clearance 0.8 mm), centres 9.72 cm
#    apart. Corner 2 (the origin of frame a) is hole 1's right top corner, 3 its left top
#    corner; 7 is hole 2's right top corner; 10 is the top surface right of hole 1, 11
#    hole 1's bottom, 12 its left wall, 15 hole 2's left wall, 16 hole 2's bottom.
#  - Hole 1 is 2.0 cm deep and hole 2 2.6 cm deep, so the inserted casing seats on leg 1's
#    tip only ({a-11, b-11}, leg 2 free in its hole). With equal depths both tips would land
#    at once, a change of four pairs, which the paper's one-contact-at-a-time Petri net
#    cannot express; the paper does not describe the seated state.
#  - Relative angle 30° is alpha = +30°: the casing tilted with leg 1 low, approaching from
#    the right. The paper's trajectory is then: land a on 10 ({a-10}), slide left until a
#    reaches corner 2 ({a-10, e-2}), ride over the edge into hole 1 ({e-2}), wedge and
#    rotate upright ({e-2, b-12}, ...), leg 2 meeting hole 2 (h-7, d-15).
#  - Mass 0.5 kg, friction 0.3 (aluminium on aluminium, lubricated), damage limit 100 N:
#    assumed.
deca_task: 1
name: dual_peg
description: >
  Dual peg-in-the-hole experiment of McCarragher & Asada §5 (Table 2, Table 3), reconstructed.
units: {length: cm, angle: deg, force: N, mass: kg}
view: {y_axis: down}

workpiece:
  mass: 0.5
  polygons:
    - outline:
        - {vertex: i, at: [-6.0, 0.0], surface: m}    # m: top
        - {vertex: j, at: [6.0, 0.0], surface: e}     # e: right end = leg 1's outer side
        - {vertex: a, at: [6.0, 3.9], surface: n}     # n: leg 1's tip
        - {vertex: b, at: [3.72, 3.9], surface: f}    # f: leg 1's inner side
        - {vertex: k, at: [3.72, 1.5], surface: o}    # o: underside between the legs
        - {vertex: l, at: [-3.72, 1.5], surface: h}   # h: leg 2's inner side
        - {vertex: c, at: [-3.72, 3.9], surface: p}   # p: leg 2's tip
        - {vertex: d, at: [-6.0, 3.9], surface: g}    # g: left end = leg 2's outer side

fixture:
  polygons:
    - outline:
        - {vertex: 20, at: [-22.0, 0.0], surface: 18}   # 18: top, left of hole 2
        - {vertex: 6, at: [-12.08, 0.0], surface: 15}   # 15: hole 2's left wall
        - {vertex: 8, at: [-12.08, 2.6], surface: 16}   # 16: hole 2's bottom
        - {vertex: 9, at: [-9.72, 2.6], surface: 17}    # 17: hole 2's right wall
        - {vertex: 7, at: [-9.72, 0.0], surface: 14}    # 14: top between the holes
        - {vertex: 3, at: [-2.36, 0.0], surface: 12}    # 12: hole 1's left wall
        - {vertex: 4, at: [-2.36, 2.0], surface: 11}    # 11: hole 1's bottom
        - {vertex: 5, at: [0.0, 2.0], surface: 13}      # 13: hole 1's right wall
        - {vertex: 2, at: [0.0, 0.0], surface: 10}      # 10: top, right of hole 1
        - {vertex: 1, at: [12.0, 0.0], surface: 19}      # 19: outer right side
        - {vertex: 21, at: [12.0, 8.0], surface: 23}     # 23: underside
        - {vertex: 22, at: [-22.0, 8.0], surface: 24}   # 24: outer left side

contact:
  friction: 0.3                 # Coulomb coefficient (assumed)
  damage_force: 100             # N (assumed)
  # force_bound stays off: with it the wrench-monitored runs at 150 cm/s fell to 28 of 30
  # and the median rose 0.49 -> 0.57 s; at the touch speed its trajectory's landings
  # keep within half the damage force (deca compile: 102 mm/s guaranteed, touch 100)

lever: auto                     # l of eq. (21): farthest vertex from frame b's origin

initial:
  pose: [-2.25, -6.9, 30.0]     # tilted 30°, corner a 0.52 cm above surface 10
  uncertainty: [0.1, 0.1, 2.0]  # ± half-widths (cm, cm, deg)

calibration: [0.2, 0.2, 1.0]     # ± fixture vs the robot's belief (cm, cm, deg): a
#                               fixture placed by hand against a dowel, not measured

goal:                           # inserted: leg 1 seated on hole 1's bottom, casing upright
  marking: [a-11, b-11]
  pose: [-6.04, -1.9, 0.0]
  tolerance: [0.04, 0.01, 0.5]

compile:
  region: {x: [-8.0, 0.5], y: [-8.0, -1.5], alpha: [-5.0, 50.0]}
  grid: [32, 32, 32]

net:
  mode: check                   # Table 3, checked against the geometry
  transitions:
    - {name: t1, from: [], to: [a-10]}
    - {name: t2, from: [a-10], to: []}
    - {name: t3, from: [a-10], to: [a-10, e-3]}
    - {name: t4, from: [a-10], to: [a-10, b-10]}
    - {name: t5, from: [a-10], to: [a-10, e-2]}
    - {name: t6, from: [a-10, e-2], to: [e-2]}
    - {name: t7, from: [e-2], to: [e-2, a-10]}
    - {name: t8, from: [e-2], to: [e-2, f-3]}
    - {name: t9, from: [e-2, f-3], to: [e-2, f-3, b-12]}
    - {name: t10, from: [e-2, f-3, b-12], to: [e-2, b-12]}
    - {name: t11, from: [e-2], to: [e-2, h-7]}
    - {name: t12, from: [e-2], to: [e-2, b-12]}
    - {name: t13, from: [e-2], to: [e-2, d-15]}
    - {name: t14, from: [e-2, b-12], to: [e-2, b-12, h-7]}
    - {name: t15, from: [e-2, b-12], to: [e-2, b-12, d-15]}
    - {name: t16, from: [e-2, b-12, h-7], to: [e-2, b-12, h-7, d-15]}
    - {name: t17, from: [e-2, b-12, h-7, d-15], to: [e-2, b-12, d-15]}

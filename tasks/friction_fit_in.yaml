# A 0.5 x 1.5 in steel pin into a 0.52 in hole (0.01 in = 0.254 mm clearance per side) with
# a high friction coefficient, mu = 0.5, seated flush on the hole's bottom. Written in
# inches, pounds-force and pounds, with y down.
#
# Not from the paper: the single peg's tilted insertion with dry steel-on-steel friction
# and an ordinary clearance (between tasks/chamfered_peg.yaml's 0.5 mm and
# tasks/tight_peg.yaml's 0.02 mm per side), in US units. Choices, each stated:
#  - Units: inches, degrees, lbf, lb (units block); deca converts to mm, rad, N, kg.
#  - Frames as tasks/single_peg.yaml: x to the right, y DOWN (view: y_axis: down; the
#    outlines are still counter-clockwise in x-y, so they look clockwise on screen), alpha
#    positive clockwise on screen (positive alpha lowers the right side). Frame b at the
#    middle of the pin's top face; a top left, d top right, b bottom right, c bottom left;
#    g the top, e the right side, f the bottom, h the left side.
#  - The hole is 0.52 in wide (x -0.26 to 0.26) and 1.0 in deep, in a fixture whose top is
#    at y = 2.0 in; sharp edges. Fixture corner 1 is the hole's right top corner, 2 its left
#    top corner; 5 the top surface right of the hole, 6 the hole's right wall, 9 its bottom,
#    7 its left wall, 8 the top surface left of the hole; 3 and 4, the bottom corners, are
#    reflex. The pin is 0.5 in longer than the hole is deep.
#  - Friction 0.5: dry steel on steel (0.5 to 0.8 in handbooks), the low end. With mu = 0.5
#    the pin wedges between the hole's walls more easily than the single peg's mu = 0.2.
#  - Goal: upright, centred, seated on the bottom, {b-9, c-9}, at (0, 1.5 in, 0). The x
#    tolerance 0.0105 in is the clearance (0.01 in: anywhere across the bottom counts) plus
#    0.0005 in (0.013 mm) for the simulation's contact overlap against a wall, as in
#    tasks/tight_peg.yaml; y 0.002 in (0.05 mm), alpha 0.5 degrees.
#  - Start: the single peg's strategy (Table 1): tilted 10 degrees, corner b resting on
#    surface 5 at x = 0.51 in (0.25 in right of corner 1), {b-5}; frame b at
#    x = 0.51 - 0.25 cos 10 + 1.5 sin 10, y = 2.0 - 0.25 sin 10 - 1.5 cos 10 (12 decimals).
#    Uncertainty +-0.04 in (1.0 mm) in x, +-0.02 in (0.5 mm) in y and +-2 degrees, as
#    tasks/tight_peg.yaml's in mm; the drawn start is put back on b-5 (runtime/run.py).
#  - Region and grid: as tasks/tight_peg.yaml's: x from 0.6 in left of the hole's axis to
#    1.0 in right of it, y from 0.48 in (12 mm) above the start to 0.1 in below the seat,
#    alpha -20 to 30 degrees; 24 nodes each (0.07 in, 0.07 in, 2.2 degrees). The room above
#    the start is the compliance peer's retreat off the surface before it turns upright
#    (lever 1.52 in x up to 12 degrees + 2 mm = 0.4 in): with 0.28 in above the start it
#    left the region in 4 of 8 trials before any other move.
#  - Mass 0.11 lb (50 g: a 0.5 in thick steel pin, 0.375 in^3 at 0.284 lb/in^3); damage
#    limit 11 lbf (48.9 N, about the 50 N the other tasks assume).
deca_task: 1
name: friction_fit_in
description: >
  A 0.5 in steel pin into a 0.52 in hole with friction 0.5, seated on the bottom (inches,
  lbf, y down).
units: {length: in, angle: deg, force: lbf, mass: lb}
view: {y_axis: down}

workpiece:
  mass: 0.11
  polygons:
    - outline:
        - {vertex: a, at: [-0.25, 0.0], surface: g}   # g: top, a -> d
        - {vertex: d, at: [0.25, 0.0], surface: e}    # e: right side, d -> b
        - {vertex: b, at: [0.25, 1.5], surface: f}    # f: bottom, b -> c
        - {vertex: c, at: [-0.25, 1.5], surface: h}   # h: left side, c -> a

fixture:
  polygons:
    - outline:
        - {vertex: 12, at: [-3.5, 2.0], surface: 8}    # 8: top, left of the hole
        - {vertex: 2, at: [-0.26, 2.0], surface: 7}    # 7: hole's left wall
        - {vertex: 3, at: [-0.26, 3.0], surface: 9}    # 9: hole's bottom
        - {vertex: 4, at: [0.26, 3.0], surface: 6}     # 6: hole's right wall
        - {vertex: 1, at: [0.26, 2.0], surface: 5}     # 5: top, right of the hole
        - {vertex: 11, at: [4.0, 2.0], surface: 10}    # 10: outer right side
        - {vertex: 13, at: [4.0, 4.5], surface: 15}    # 15: underside
        - {vertex: 14, at: [-3.5, 4.5], surface: 16}   # 16: outer left side

contact:
  friction: 0.5
  damage_force: 11
  force_bound: true             # cap landings by their predicted force too (impact,
  #                               wrist squeeze, friction: compiler/synthesis/wedge.py)

initial:
  pose: [0.524270328247, 0.479376326065, 10.0]   # tilted 10 deg, b on surface 5, {b-5}
  uncertainty: [0.04, 0.02, 2.0]

goal:                            # seated, anywhere between the walls
  marking: [b-9, c-9]
  pose: [0.0, 1.5, 0.0]
  tolerance: [0.0105, 0.002, 0.5]

compile:
  region: {x: [-0.6, 1.0], y: [0.0, 1.6], alpha: [-20.0, 30.0]}
  grid: [24, 24, 24]

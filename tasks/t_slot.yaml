# A T-shaped part (a 40 x 8 mm bar over a 10 x 20 mm stem) inserted stem first into an
# 11 mm slot, the bar seated flush on the fixture's top surface on both sides of the slot.
#
# Not from the paper: a non-convex part whose seat is four contact pairs at once. Choices,
# each stated:
#  - Units and frames as tasks/l_bracket.yaml: mm and degrees, x to the right, y DOWN,
#    alpha positive clockwise on screen (positive alpha lowers the bar's right end).
#  - The T is ONE simple, non-convex polygon (the format takes any simple counter-clockwise
#    outline and splits it into convex pieces itself; tasks/dual_peg.yaml's casing is one
#    too). The bar runs from x = -20 to 20 (y 0 to 8), the stem hangs from its middle
#    (x -5 to 5, y 8 to 28). Frame b: the middle of the bar's top face (the grip), so the
#    stem's axis is frame b's y axis. Vertices: a top left, d top right, b the bar's right
#    lower corner, k and l the stem's roots (right, left: the T's two inner corners, reflex,
#    hence not candidate pairs), p the stem's tip right, r its tip left, c the bar's left
#    lower corner. Surfaces: g the top, e the bar's right end, f the bar's underside right
#    of the stem, n the stem's right side, o its tip, s its left side, m the bar's
#    underside left of the stem, h the bar's left end.
#  - The slot is 11 mm wide (0.5 mm clearance per side), x -5.5 to 5.5, 25 mm deep, in a
#    fixture whose top is at y = 40. Its top edges are sharp (unchamfered; see
#    tasks/chamfered_peg.yaml and tasks/l_bracket.yaml for chamfered mouths). Fixture
#    corner 1 is the slot's right top corner, 2 its left top corner; 5 the top surface
#    right of the slot, 6 the slot's right wall, 9 its bottom, 7 its left wall, 8 the top
#    surface left of the slot; 3 and 4 (the slot's bottom corners) are reflex. The stem is
#    5 mm shorter than the slot is deep: the bar, not the stem's tip, seats the part.
#  - Goal: the bar flush on the top surface on both sides, {b-5, c-8, 1-f, 2-m}: the bar's
#    two lower corners on the top surface and the slot's two top corners under the bar's
#    underside. Entered by a multi-pair event (one end of the bar landed, the other lands,
#    gaining the rest at once). Centred in the slot (x = 0); the x tolerance 0.51 mm is the
#    clearance (0.5 mm: wherever the stem sits across the slot) plus 0.01 mm for the
#    simulation's contact overlap, as in tasks/tight_peg.yaml (with exactly 0.5 mm, a part
#    seated with its stem against the right wall sat at x = 0.5002 mm, outside the box, and
#    2 of 8 trials at 37 cm/s timed out seated there); y 0.05 mm, alpha 0.5 degrees.
#  - Start: above the slot, the stem's tip 5 mm above the top surface, upright;
#    uncertainty +-0.3 mm in x (less than the clearance: the mouth is not chamfered),
#    +-0.5 mm in y, +-1 degree, as tasks/l_bracket.yaml.
#  - Region: x and alpha within +-6 mm / +-6 degrees of the slot's axis, y from 7 mm above
#    the start down to 2 mm below the seat; the grid is finer along y, the long axis
#    (tasks/l_bracket.yaml's region and grid).
#  - Mass 0.05 kg, friction 0.3, damage limit 50 N: as tasks/l_bracket.yaml's (assumed).
deca_task: 1
name: t_slot
description: >
  A T-shaped part (one non-convex polygon) with its stem into an 11 mm slot, its bar seated
  flush on the top surface on both sides.
units: {length: mm, angle: deg, force: N, mass: kg}
view: {y_axis: down}

workpiece:
  mass: 0.05
  polygons:
    - outline:
        - {vertex: a, at: [-20.0, 0.0], surface: g}    # g: top, a -> d
        - {vertex: d, at: [20.0, 0.0], surface: e}     # e: bar's right end, d -> b
        - {vertex: b, at: [20.0, 8.0], surface: f}     # f: bar's underside right, b -> k
        - {vertex: k, at: [5.0, 8.0], surface: n}      # n: stem's right side, k -> p (k reflex)
        - {vertex: p, at: [5.0, 28.0], surface: o}     # o: stem's tip, p -> r
        - {vertex: r, at: [-5.0, 28.0], surface: s}    # s: stem's left side, r -> l
        - {vertex: l, at: [-5.0, 8.0], surface: m}     # m: bar's underside left, l -> c (l reflex)
        - {vertex: c, at: [-20.0, 8.0], surface: h}    # h: bar's left end, c -> a

fixture:
  polygons:
    - outline:
        - {vertex: 12, at: [-80.0, 40.0], surface: 8}    # 8: top, left of the slot
        - {vertex: 2, at: [-5.5, 40.0], surface: 7}     # 7: slot's left wall
        - {vertex: 3, at: [-5.5, 65.0], surface: 9}     # 9: slot's bottom
        - {vertex: 4, at: [5.5, 65.0], surface: 6}      # 6: slot's right wall
        - {vertex: 1, at: [5.5, 40.0], surface: 5}      # 5: top, right of the slot
        - {vertex: 11, at: [80.0, 40.0], surface: 10}   # 10: outer right side
        - {vertex: 13, at: [80.0, 100.0], surface: 15}  # 15: underside
        - {vertex: 14, at: [-80.0, 100.0], surface: 16} # 16: outer left side

contact:
  friction: 0.3
  damage_force: 50
  force_bound: true             # cap landings by their predicted force too (impact,
  #                               wrist squeeze, friction: compiler/synthesis/wedge.py)

initial:
  pose: [0.0, 7.0, 0.0]          # stem's tip 5 mm above the top surface, over the slot
  uncertainty: [0.3, 0.5, 1.0]

goal:                            # bar flush on the top on both sides, stem in the slot
  marking: [b-5, c-8, 1-f, 2-m]
  pose: [0.0, 32.0, 0.0]
  tolerance: [0.51, 0.05, 0.5]

compile:
  region: {x: [-6.0, 6.0], y: [0.0, 34.0], alpha: [-6.0, 6.0]}
  grid: [16, 32, 16]

# An L-bracket (two polygons: a 40 x 8 mm arm and an 8 x 20 mm leg) whose leg goes into a
# 9 mm slot in the floor, seated with its arm flush on the floor beside the slot.
#
# Not from the paper: the gallery of issue 13 (item 6), a non-convex part. Choices, each
# stated:
#  - Units and frames as tasks/tight_peg.yaml: mm and degrees, x to the right, y DOWN,
#    alpha positive clockwise on screen (positive alpha lowers the arm's free end).
#  - The bracket is a rotated L (a "Γ"): the arm runs from x = -4 to 36 (y 0 to 8), the leg
#    hangs from the arm's left end (x -4 to 4, y 8 to 28). Frame b: the leg's axis at the
#    arm's top. Two polygons, each convex, sharing the leg's top edge m (internal: nothing
#    can touch it). The arm: a top left, d top right, b bottom right (the free end's lower
#    corner), c bottom left; g the top, e the free end, f the arm's underside, h the left
#    end. The leg: k top left (the same point as c), l top right (where the leg meets the
#    underside: the L's inner, reflex corner; a convex vertex of the leg polygon, so a
#    candidate pair, touchable only flush), p tip right, r tip left; m top (internal),
#    n the leg's right side, o its tip, s its left side.
#  - The slot is 9 mm wide (0.5 mm clearance per side), x -4.5 to 4.5, 25 mm deep, in a
#    floor whose top is at y = 40. Its two top edges are broken by 1 mm x 45 degree
#    chamfers, as a machined slot's are: fixture corner 1 is where the right chamfer meets
#    the floor (5.5, 40), 21 where it meets the right wall (4.5, 41); 2 and 20 the same on
#    the left. 5 the floor right of the slot, 19 the right chamfer, 6 the slot's right
#    wall, 9 its bottom, 7 its left wall, 18 the left chamfer, 8 the floor left of the
#    slot; 3 and 4 (the slot's bottom corners) are reflex. Why the chamfers: with sharp
#    edges the planner's route pushed the leg against the right wall and landed the arm
#    there, where the slot's corner sits exactly in the L's inner corner l (one point on
#    two surfaces of each body, a five-pair coincidence); that table's accuracy p95 was
#    27 degrees and no trial inserted at 150 cm/s (the gallery report). The leg is 5 mm shorter than the slot is deep: the arm, not the leg's tip,
#    seats the part.
#  - Goal: the arm flush on the floor right of the slot, {b-5, 1-f}: the free end's corner
#    on the floor and the chamfer's outer corner 1 under the arm, beside the L's notch. Centred
#    in the slot (x = 0); the x tolerance is the clearance (+-0.5 mm: wherever the leg sits
#    across the slot), y 0.05 mm, alpha 0.5 degrees.
#  - Start: above the slot, the leg's tip 5 mm above the floor, upright; uncertainty
#    +-0.3 mm in x (less than the clearance: the slot has no chamfer, see
#    tasks/chamfered_peg.yaml for one), +-0.5 mm in y, +-1 degree.
#  - Region: x and alpha within +-6 mm / +-6 degrees of the slot's axis, y from 7 mm above
#    the start down to the seat; the grid is finer along y, the long axis.
#  - Mass 0.05 kg, friction 0.3, damage limit 50 N: as the corner block's (assumed).
deca_task: 1
name: l_bracket
description: >
  An L-bracket (two polygons) with its leg into a 9 mm slot, its arm seated flush on the
  floor (issue 13's gallery).
units: {length: mm, angle: deg, force: N, mass: kg}
view: {y_axis: down}

workpiece:
  mass: 0.05
  polygons:
    - outline:                                         # the arm
        - {vertex: a, at: [-4.0, 0.0], surface: g}     # g: top, a -> d
        - {vertex: d, at: [36.0, 0.0], surface: e}     # e: free end, d -> b
        - {vertex: b, at: [36.0, 8.0], surface: f}     # f: underside, b -> c
        - {vertex: c, at: [-4.0, 8.0], surface: h}     # h: left end, c -> a
    - outline:                                         # the leg
        - {vertex: k, at: [-4.0, 8.0], surface: m}     # m: top (internal), k -> l
        - {vertex: l, at: [4.0, 8.0], surface: n}      # n: right side, l -> p
        - {vertex: p, at: [4.0, 28.0], surface: o}     # o: tip, p -> r
        - {vertex: r, at: [-4.0, 28.0], surface: s}    # s: left side, r -> k

fixture:
  polygons:
    - outline:
        - {vertex: 12, at: [-80.0, 40.0], surface: 8}    # 8: floor, left of the slot
        - {vertex: 2, at: [-5.5, 40.0], surface: 18}    # 18: left edge's 1 mm chamfer
        - {vertex: 20, at: [-4.5, 41.0], surface: 7}    # 7: slot's left wall
        - {vertex: 3, at: [-4.5, 65.0], surface: 9}     # 9: slot's bottom
        - {vertex: 4, at: [4.5, 65.0], surface: 6}      # 6: slot's right wall
        - {vertex: 21, at: [4.5, 41.0], surface: 19}    # 19: right edge's 1 mm chamfer
        - {vertex: 1, at: [5.5, 40.0], surface: 5}      # 5: floor, right of the slot
        - {vertex: 11, at: [80.0, 40.0], surface: 10}   # 10: outer right side
        - {vertex: 13, at: [80.0, 100.0], surface: 15}  # 15: underside
        - {vertex: 14, at: [-80.0, 100.0], surface: 16} # 16: outer left side

contact:
  friction: 0.3
  damage_force: 50
  force_bound: true             # cap landings by their predicted force too (impact,
  #                               wrist squeeze, friction: compiler/synthesis/wedge.py)

initial:
  pose: [0.0, 7.0, 0.0]          # leg's tip 5 mm above the floor, over the slot
  uncertainty: [0.3, 0.5, 1.0]

goal:                            # arm flush on the floor, leg centred in the slot
  marking: [b-5, 1-f]
  pose: [0.0, 32.0, 0.0]
  tolerance: [0.5, 0.05, 0.5]

compile:
  region: {x: [-6.0, 6.0], y: [0.0, 34.0], alpha: [-6.0, 6.0]}
  grid: [16, 32, 16]

# A 20 x 40 mm block into a 21 mm slot whose axis is inclined 25 degrees from the vertical,
# seated flush on the slot's bottom: the goal orientation is alpha = 25 degrees, not 0.
#
# Not from the paper: a slot that is not aligned with the fixture's frame. Choices, each
# stated:
#  - Units and frames as tasks/chamfered_peg.yaml: mm and degrees, x to the right, y DOWN,
#    alpha positive clockwise on screen. Frame b at the middle of the block's top face;
#    a top left, d top right, b bottom right, c bottom left; g the top, e the right side,
#    f the bottom, h the left side.
#  - The fixture's top surface is horizontal, at y = 50. The slot's axis leaves it at
#    (0, 50) and runs down and to the LEFT, 25 degrees from the vertical: along
#    u = (-sin 25, cos 25), the direction of frame b's y axis at alpha = +25 degrees. Across
#    it, w = (cos 25, sin 25). The slot is 21 mm wide (0.5 mm clearance per side: walls at
#    w = -10.5 and +10.5) and 30 mm deep along its axis, its bottom square to the axis.
#    Coordinates (12 decimals, so that the seat is exact): the walls meet the top surface at
#    x = -/+10.5 / cos 25 = -/+11.585468149106; the bottom corners are (0, 50) + 30 u -/+
#    10.5 w. Fixture corner 1 is the slot's right top corner (an obtuse 115 degree edge),
#    2 its left top corner (an acute 65 degree edge that overhangs the slot); 5 the top
#    surface right of the slot, 6 the slot's right wall (the lower one), 9 its bottom,
#    7 its left wall, 8 the top surface left of the slot; 3 and 4, the bottom corners, are
#    reflex. Sharp edges, no chamfers. The block is 10 mm longer than the slot is deep:
#    seated, it stands 5 mm (right side) to 15 mm (left side) out of the mouth, where the
#    grip is.
#  - Goal: aligned with the axis (alpha = 25 degrees), seated on the bottom and centred
#    across the slot, {b-9, c-9}: frame b at (0, 50) - 10 u. Tolerance: a seated block
#    anywhere across the clearance (+-0.5 mm along w) is at x +-0.5 cos 25 = +-0.453 mm and
#    y +-0.5 sin 25 = +-0.211 mm from the centred pose, so x +-0.46 mm and y +-0.22 mm (with
#    both of the bottom's pairs required, only seated poses count); alpha 0.5 degrees.
#  - Start: already aligned with the axis (alpha = 25 degrees: the robot knows which way
#    the slot runs), on the axis, its lowest corner b 5 mm above the top surface;
#    uncertainty +-0.3 mm in x (less than the clearance: the mouth is not chamfered),
#    +-0.5 mm in y, +-1 degree, as tasks/l_bracket.yaml.
#  - Region: an axis-aligned box around the inclined path, x 6 mm beyond both ends of it,
#    y from 7 mm above the start down to 2 mm below the seat, alpha +-6 degrees around
#    25; the grid [32, 32, 16] keeps about tasks/l_bracket.yaml's spacing across the slot
#    (0.95 mm in x, 1.5 mm in y, 0.8 degrees).
#  - Mass 0.1 kg, friction 0.2, damage limit 50 N: as tasks/chamfered_peg.yaml's block
#    (assumed there).
deca_task: 1
name: inclined_slot
description: >
  A 20 x 40 mm block into a 21 mm slot inclined 25 deg from the vertical, seated on its
  bottom (goal alpha = 25 deg).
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
        - {vertex: 12, at: [-80.0, 50.0], surface: 8}                          # 8: top, left of the slot
        - {vertex: 2, at: [-11.585468149106, 50.0], surface: 7}                # 7: slot's left wall
        - {vertex: 3, at: [-22.194779616106, 72.751741862822], surface: 9}     # 9: slot's bottom
        - {vertex: 4, at: [-3.162316088336, 81.626725359377], surface: 6}      # 6: slot's right wall
        - {vertex: 1, at: [11.585468149106, 50.0], surface: 5}                 # 5: top, right of the slot
        - {vertex: 11, at: [80.0, 50.0], surface: 10}                          # 10: outer right side
        - {vertex: 13, at: [80.0, 110.0], surface: 15}                         # 15: underside
        - {vertex: 14, at: [-80.0, 110.0], surface: 16}                        # 16: outer left side

contact:
  friction: 0.2
  damage_force: 50
  # force_bound stays off although deca compile warns (touch 250 mm/s, 137 guaranteed):
  # with it, 17 of 30 at 37 cm/s with the wrench monitor -- slower in {2-f}, the block
  # took the slot's wrong side, {2-h}, and jammed there up to 56 N (docs/results.md)

initial:
  pose: [21.206970079661, 4.521505901127, 25.0]   # on the axis, b 5 mm above the top
  uncertainty: [0.3, 0.5, 1.0]

goal:                            # seated on the slot's bottom, centred, along the axis
  marking: [b-9, c-9]
  pose: [4.226182617407, 40.936922129634, 25.0]
  tolerance: [0.46, 0.22, 0.5]

compile:
  region: {x: [-2.0, 27.5], y: [-2.5, 43.0], alpha: [19.0, 31.0]}
  grid: [32, 32, 16]

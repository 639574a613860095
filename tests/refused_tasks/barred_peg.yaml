# Refused on purpose (tests/test_refusals.py): tasks/single_peg.yaml with a bar across the
# hole's mouth. The bar's underside is 1.2 cm above the top surface (y down: at y = 3.928 cm,
# the surface at 5.128 cm) and spans x = -0.5 .. 2.3 cm, the mouth -0.2 .. 2.0 cm and a
# little more. The peg, 2 x 3 cm, tilted at most 30 degrees in the region, cannot pass under
# it, so free space is two regions: above and beside the bar, and in the hole below it.
# "No contact" occurs in both, and a net with one null place would join {b-5} (outside) to
# {1-e}, {b-6}, ... (inside) through it. The peg starts right of the bar, on surface 5.
deca_task: 1
name: barred_peg
description: >
  The single peg with a bar across the hole's mouth, 1.2 cm above the top surface: the peg
  cannot pass under it, so the goal cannot be reached (a task deca must refuse).
units: {length: cm, angle: deg, force: N, mass: kg}
view: {y_axis: down}

workpiece:                      # frame b; outlines have positive signed area in x-y
  mass: 0.1
  polygons:
    - outline:
        - {vertex: a, at: [-1.0, 0.0], surface: g}   # surface g: a -> d (top)
        - {vertex: d, at: [1.0, 0.0], surface: e}    # surface e: d -> b (right side)
        - {vertex: b, at: [1.0, 3.0], surface: f}    # surface f: b -> c (bottom)
        - {vertex: c, at: [-1.0, 3.0], surface: h}   # surface h: c -> a (left side)

fixture:                        # frame a
  polygons:
    - outline:
        - {vertex: 12, at: [-9.0, 5.12807144], surface: 8}   # 8: top, left of the hole
        - {vertex: 2, at: [-0.2, 5.12807144], surface: 7}    # 7: hole's left wall
        - {vertex: 3, at: [-0.2, 9.12807144], surface: 9}    # 9: hole's bottom
        - {vertex: 4, at: [2.0, 9.12807144], surface: 6}     # 6: hole's right wall
        - {vertex: 1, at: [2.0, 5.12807144], surface: 5}     # 5: top, right of the hole
        - {vertex: 11, at: [11.0, 5.12807144], surface: 10}   # 10: outer right side
        - {vertex: 13, at: [11.0, 11.12807144], surface: 15}  # 15: underside
        - {vertex: 14, at: [-9.0, 11.12807144], surface: 16} # 16: outer left side
    - outline:                  # the bar: 1.2 cm above surface 8/5, across the hole's mouth
        - {vertex: 21, at: [-0.5, 3.42807144], surface: 33}  # 33: the bar's top
        - {vertex: 22, at: [2.3, 3.42807144], surface: 32}   # 32: its right end
        - {vertex: 23, at: [2.3, 3.92807144], surface: 31}   # 31: its underside
        - {vertex: 24, at: [-0.5, 3.92807144], surface: 34}  # 34: its left end

contact:
  friction: 0.2                 # Coulomb coefficient, peg on fixture (assumed)
  damage_force: 50              # N: a contact force above this damages the part (assumed)

lever: auto                     # l of eq. (21): farthest vertex from frame b's origin

initial:
  pose: [4.0, 2.0, 10.0]        # right of the bar, in state {b-5}
  uncertainty: [0.1, 0.05, 2.0] # ± half-widths (cm, cm, deg)

goal:                           # end of the paper's example: flush against the right wall
  marking: [1-e, b-6]
  pose: [1.0, 4.5, 0.0]         # peg upright, its top below the bar
  tolerance: [0.02, 1.4, 0.5]   # ± (cm, cm, deg)

compile:
  region: {x: [-1.5, 4.5], y: [1.0, 6.5], alpha: [-20.0, 30.0]}
  grid: [24, 24, 24]


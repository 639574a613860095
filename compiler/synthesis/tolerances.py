"""Every numeric tolerance of velocity synthesis, named once, with the reason for its value.

The rows g_k are unit vectors and u has ||u|| <= 1, so margins, distances and dot products
are all O(1): the tolerances below are absolute. Changing any of them changes the compiled
tables (tools/same_tables.py will say so).
"""
from __future__ import annotations

# --- feasibility -------------------------------------------------------------------------
TOL = 1e-9            # default `tol`: a command is strictly feasible when its max-min margin
                      # t* > TOL. Well above the solvers' rounding (~1e-15) and Clarabel's
                      # TIGHT accuracy (~1e-12), far below any margin that matters (>= 1e-3).
ZERO_T = 1e-10        # tests: below this t is 0 to rounding (invariance checks)

# --- divisions -----------------------------------------------------------------------------
TINY = 1e-300         # lower bound of a denominator that has already been tested nonzero
                      # (np.maximum(x, TINY) only keeps np.where's unused branch finite)
BIG = 1e300           # added to a support's squared distance to rule it out (d2 <= 4
                      # otherwise, so BIG / 2 separates ruled-out from real)

# --- the exact min-norm enumeration (maxmin.py) --------------------------------------------
EPS_OPT = 1e-12       # optimality condition p . (g_k - p) >= -EPS_OPT (rows have unit length:
                      # rounding of a dot product is ~1e-16, so 1e-12 is safe and still tight)
EPS_DEGEN = 1e-14     # relative squared edge length below which an edge is degenerate
EPS_THIN = 1e-8       # sin^2 of a triangle's angle below which its Gram solve is not trusted
                      # (its plane normal still enters the fallback, computed stably)
EPS_ZERO = 1e-15      # ||p|| below this: the origin lies on the hull (t = 0 to rounding)
SLACK = 1e-9          # near-tie re-ranking: feet this far outside their simplex still count
TIE = 1e-9            # near-tie re-ranking: squared distances within this of the smallest
TIES = 8              # near-tie re-ranking: at most this many candidates per instance
NEAR_ZERO = 1e-8      # squared distances below this are re-ranked in coordinates (the Gram
                      # distance loses half its digits as t -> 0)
UNIT_RTOL = 1e-12     # rows whose largest norm is 1 to this are solved without rescaling
CHUNK = 1024          # instances per vectorised block (keeps the (n, #supports) arrays in cache)

# --- relaxation (relax.py) ---------------------------------------------------------------
CERT = 1e-11          # a row set within this distance of the origin certifies infeasibility
                      # (CERT + rounding < TOL: a drop set keeping it cannot become feasible)
FOOT_IN = 1e-12       # a conflict's foot counts as inside its segment/triangle to this
DEGEN_AREA = 1e-24    # squared normal length below which a triangle is degenerate (no conflict)
DEGEN_VOLUME = 1e-12  # |[g_i, g_j, g_k]| of unit rows below which a tetrahedron's sign test is
                      # rounding (four rows in a plane: no conflict; a face near 0 is caught
                      # as a triangle)

# --- kept contacts (keep.py) -------------------------------------------------------------
RANK_SV = 1e-9        # singular value of the kept contacts' unit normals that counts for rank
PROJ_ZERO = 1e-9      # a row whose tangent-space projection is shorter than this is a zero row
INWARD_ZERO = 1e-12   # a summed inward normal shorter than this gives no preload direction

# --- the posture step (posture.py) ---------------------------------------------------------
POST_FEAS = 1e-10     # a candidate satisfies g_k . u >= d - POST_FEAS
BALL = 1e-9           # a candidate satisfies ||u|| <= 1 + BALL
POST_ZERO = 1e-12     # norms (of c, of a projected c, of g_k x g_j) and determinants below
                      # this are degenerate: the candidate built from them is skipped

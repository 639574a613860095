"""The executor's choice of corner in a table cell of two regimes (the `closing_corner`
event of runtime/executor.py): a mixin of NetController.

A cell whose corners are not one regime (runtime lookups take the nearest feasible corner
there, compiler/tables/grid.py) may hold commands solved on both sides of a surface's end.
Where the planned pair's vertex projects past that end, the nearest corner's command is
kept only if it closes the pair's distance to its segment at q.

In Python floats (the contact model's scalar geometry, compiler/synthesis/scalar_geometry.py,
which the exported C mirrors: deca_rule.c closing_corner).
"""
from __future__ import annotations

from math import cos, sin

CLOSING_EPS = 1e-9       # 1 (mm per mm of command): a closing rate below this is none
CLOSING_NEAR = 0.01      # mm: within this of contact the nearest corner's command stands


class CornerChoice:
    """NetController's corner choice (needs: _geom, _geometry, lever, _count)."""

    def _closing_corner(self, field, pair, x, y, a, ux, uy, ua):
        """In a cell of two regimes the stored command of the nearest corner may have been
        computed where the planned pair's vertex lies on the other side of its surface's
        end (the single peg's bottom on the hole's corner 1, its corner b a little past the
        corner over the top: the command that makes b-6 from inside the hole pushes b along
        the top instead). Where the vertex projects past an end of the segment, more than
        CLOSING_NEAR from it, keep the command if it closes that distance, else take the
        heaviest feasible corner whose command does. None: keep it. Not within the
        segment's span: there the nodes' commands are one regime's (the dual peg's
        sliding toward 2-e opens it at first, and replacing that command damaged it)."""
        geom = self._geom or self._geometry()
        c, s = cos(a), sin(a)
        if 0.0 <= geom.evaluate(pair, c, s, x, y)[2] <= 1.0:
            return None
        d, (gx, gy, ga) = geom.segment(pair, c, s, x, y)
        if d <= CLOSING_NEAR:
            return None
        lever = self.lever
        if gx * ux + gy * uy + ga * ua / lever < -CLOSING_EPS:
            return None
        corners = getattr(field, "corners_at", None)
        for cx, cy, ca, v in (corners(x, y, a) if corners is not None else ()):
            if gx * cx + gy * cy + ga * ca / lever < -CLOSING_EPS:
                self._count("closing_corner")
                return cx, cy, ca, v
        return None

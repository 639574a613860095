"""The command sources a NetController can act on (runtime/executor.py's docstring): the
compiled tables (numpy only), and the adapter that gives any source (the online one) the
field interface."""
from __future__ import annotations

from math import inf

from .records import Command


class TableSource:
    """Commands interpolated from the compiled tables (numpy only).

    A source answers command(marking, transition, q) -> Command | None and
    cap(marking, transition, q, u) -> mm/s. This one also gives, per marking, its *field*:
    an object answering both in Python floats -- command_at(x, y, a, px, py, pa) -> (ux,
    uy, ua, vmax, mode, clamped, vmax at p) | None, the cap at a second configuration p
    (the predicted one) answered with the command, and cap_at(x, y, a, ux, uy, ua) -> mm/s
    -- the marking's Table (compiler/tables/interp.py). NetController uses a source's
    fields when it has them."""

    name = "table"

    def __init__(self, tables):
        self.tables = tables
        self._table = {m: e.table for m, e in tables.entries.items()}
        self._regain = {m: e.regain for m, e in tables.entries.items()}

    def covers(self, marking) -> bool:
        return marking in self._table

    def command(self, marking, transition, q) -> Command | None:
        look = self.tables.entries[marking].table.lookup(q)
        if look.mode == "none":
            return None
        return Command(look.u, look.vmax, look.mode, look.clamped)

    def cap(self, marking, transition, q, u) -> float:
        """mm/s: the approach-speed cap at q (the one stored with the command there)."""
        look = self.tables.entries[marking].table.lookup(q)
        return float("inf") if look.mode == "none" else look.vmax

    def field(self, marking, transition):
        """The field of (marking, transition): command() and cap() in Python floats."""
        return self._table[marking]

    def regain_cap(self, marking):
        """The cap of a regain move onto a policy marking's pairs, tabulated
        (compiler/tables/regain.py): a Table answering covers(x, y, a) and cap_at."""
        return self._regain[marking]


class _SourceField:
    """The field of (marking, transition) for a source without fields (the online one):
    its command() and cap() with the floats packed and unpacked."""

    __slots__ = ("source", "marking", "transition")

    def __init__(self, source, marking, transition):
        self.source, self.marking, self.transition = source, marking, transition

    def command_at(self, x, y, a, px=None, py=None, pa=None):
        cmd = self.source.command(self.marking, self.transition, (x, y, a))
        if cmd is None:
            return None
        u = cmd.u
        ux, uy, ua = float(u[0]), float(u[1]), float(u[2])
        vp = inf if px is None else self.cap_at(px, py, pa, ux, uy, ua)
        return ux, uy, ua, float(cmd.vmax), cmd.mode, cmd.clamped, vp

    def cap_at(self, x, y, a, ux, uy, ua):
        return float(self.source.cap(self.marking, self.transition, (x, y, a), (ux, uy, ua)))

"""The one place deca reads pymunk's private contact data (an adapter, kept small).

Why private: the contact labelling and the per-contact forces need, for every contact
point of an arbiter, both bodies' contact points and that point's accumulated normal and
tangential impulses (chipmunk's jnAcc, jtAcc). pymunk 7's public Arbiter API gives the
points (`contact_point_set`: point_a, point_b, distance) and only the arbiter's summed
`total_impulse`, so the split of a flush contact's force between its two corners is not
public. Reading the struct is also cheaper: measured on the dual peg in contact, the
public `contact_point_set` + `shapes` + `total_impulse` path costs 5.5 us per arbiter
(median), the struct read 1.3 us, and a run makes ~1e5 arbiter reads per simulated second.

tests/test_world.py::test_private_contact_adapter checks, at every arbiter of a sliding
contact, that the points read here equal the public `contact_point_set` and that the
impulses sum to the public `total_impulse`: it fails loudly if a pymunk release changes
the struct.
"""
from __future__ import annotations


def shape_key(shape):
    """A key identifying a shape inside arbiter callbacks (the chipmunk shape pointer)."""
    return shape._shape


def read_arbiter(arbiter):
    """(key_a, key_b, nx, ny, points) of an arbiter, copied out (arbiters are transient).

    n = (nx, ny) is chipmunk's normal from shape a to shape b; points are
    (r1x, r1y, r2x, r2y, jn, jt): the contact point relative to each body's centre of
    gravity (mm) and the accumulated normal / tangential impulses (pymunk units).
    """
    raw = arbiter._arbiter
    pts = []
    for i in range(raw.count):
        c = raw.contacts[i]
        pts.append((c.r1.x, c.r1.y, c.r2.x, c.r2.y, c.jnAcc, c.jtAcc))
    return raw.a, raw.b, raw.n.x, raw.n.y, pts

"""The data passed between the compiler's stages: immutable, hashable, with units.

Internal units everywhere: lengths mm, angles rad, forces N, masses kg (see units.py).
A configuration q = (x, y, alpha) places frame b (the workpiece) in frame a (the fixture).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from compiler.task.units import Units

Marking = frozenset  # a contact state: frozenset of pair labels such as "b-5"; empty = null


@dataclass(frozen=True)
class Polygon:
    """A simple polygon of one body, listed with positive signed area (CCW in x-y)."""

    vertices: tuple      # ((x, y), ...) in mm, in the body's own frame
    vertex_labels: tuple  # label of vertex i
    surface_labels: tuple  # label of the surface from vertex i to vertex i+1


@dataclass(frozen=True)
class Body:
    """A rigid body made of one or more simple polygons (workpiece: frame b; fixture: a)."""

    name: str            # "workpiece" or "fixture"
    polygons: tuple      # (Polygon, ...)


@dataclass(frozen=True)
class Pair:
    """A contact pair (phi, psi): vertex `vertex` of one body on surface `surface` of the other."""

    vertex: str          # vertex label (letter on the workpiece, number on the fixture)
    surface: str         # surface label on the other body
    workpiece_vertex: bool  # True: workpiece vertex on a fixture surface ("b-5")

    @property
    def label(self) -> str:
        return f"{self.vertex}-{self.surface}"


@dataclass(frozen=True)
class Wrist:
    """The compliant wrist between the robot's grip and frame b: the simulator's coupling and
    the compiler's model of the force after a contact (compiler/synthesis/impact.py)."""

    stiffness: float = 5.0            # N/mm, in x and y
    angular_stiffness: float | None = None  # N mm/rad; None: stiffness * lever^2
    damping_ratio: float = 0.7        # of each axis with the part's mass / inertia


@dataclass(frozen=True)
class ListedTransition:
    """A transition named in the task file (as in the paper's Table 3)."""

    name: str
    source: Marking      # from-marking
    target: Marking      # to-marking


@dataclass(frozen=True)
class Task:
    """A validated task file, converted to internal units."""

    name: str
    path: str            # the file it came from
    text: str            # the file's full text (stored in table files)
    sha256: str          # of `text`, as UTF-8
    units: Units         # the file's declared units, for reporting
    description: str
    y_axis_down: bool    # drawing only: the file's y axis points down (as in the paper)
    workpiece: Body      # in frame b
    fixture: Body        # in frame a
    mass: float          # kg, workpiece
    inertia: float       # kg mm^2 about frame b's origin (from the polygons, uniform density)
    friction: float      # Coulomb coefficient, workpiece on fixture
    damage_force: float  # N, contact force above which the part counts as damaged
    touch_speed: float   # mm/s, closing speed allowed at the moment of contact
    brake_time: float    # s, the closing speed allowed grows by distance / brake_time
    lever: float         # mm, l of eq. (21)
    lever_auto: bool     # True when l was derived from the geometry
    initial_pose: tuple  # (mm, mm, rad)
    initial_uncertainty: tuple  # half-widths (mm, mm, rad)
    goal_marking: Marking
    goal_pose: tuple     # (mm, mm, rad)
    goal_tolerance: tuple  # half-widths (mm, mm, rad)
    region: tuple        # ((xlo, xhi), (ylo, yhi), (alo, ahi)) in mm, mm, rad
    grid: tuple          # (nx, ny, nalpha) grid nodes for the velocity tables
    net_mode: str        # "restrict" (listed places/transitions define the net) or "check"
    net_places: tuple | None = None        # pair labels listed in the file
    net_transitions: tuple | None = None   # (ListedTransition, ...)
    lines: dict = field(default_factory=dict, compare=False, hash=False, repr=False)
    wrist: Wrist = Wrist()
    reaction_time: float = 0.003  # s: the robot keeps its last command this long after a
    #                               contact (interface delay + a control tick)
    force_bound: bool = False     # the approach cap also bounds the predicted force of a
    #                               landing (compiler/synthesis/impact.py)
    calibration: tuple = (0.0, 0.0, 0.0)  # half-widths (mm, mm, rad): how far the fixture
    #                               may be from where the robot believes it is (its pose in
    #                               the believed frame a: translation, then rotation about
    #                               frame a's origin)

    def q_out(self, q) -> list:
        """q in the task file's units, for reports."""
        return [float(v) for v in self.units.q_from_internal(q)]


def marking_label(marking, order=None) -> str:
    """'null' or '{a-10, e-2}' with pairs in place order (or sorted)."""
    if not marking:
        return "null"
    pairs = sorted(marking, key=(order.index if order else None))
    return "{" + ", ".join(pairs) + "}"


def marking_list(marking, order=None) -> list:
    """The JSON form of a marking: a list of pair labels, [] for no contact."""
    return sorted(marking, key=(order.index if order else None))

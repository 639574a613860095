"""The shape of a task file, as pydantic models (types, ranges, unknown keys).

pydantic checks structure; task.py adds what a schema cannot say (labels, geometry,
realizability) and turns both kinds of failure into one-line errors with file and line.
`deca schema` prints the JSON Schema generated from these models.
"""
from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field

# finite only: .nan or .inf in a coordinate or range would slip past every geometric check;
# and at most BIG in size: 1.0e+308 cm is inf in mm, and 1.0e+200 squares to inf in an area
BIG = 1e9
Num = Annotated[float, Field(strict=True, ge=-BIG, le=BIG, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(strict=True, ge=0, le=BIG, allow_inf_nan=False)]
Pos = Annotated[float, Field(strict=True, gt=0, le=BIG, allow_inf_nan=False)]
Point = Annotated[list[Num], Field(min_length=2, max_length=2)]
Triple = Annotated[list[Num], Field(min_length=3, max_length=3)]
NonNegTriple = Annotated[list[NonNeg], Field(min_length=3, max_length=3)]
Range = Annotated[list[Num], Field(min_length=2, max_length=2)]
Label = Union[Annotated[int, Field(strict=True, ge=0)], Annotated[str, Field(strict=True, min_length=1)]]
PairLabel = Annotated[str, Field(strict=True)]


class Raw(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class UnitsSpec(Raw):
    length: Literal["mm", "cm", "m", "in"]
    angle: Literal["deg", "rad"]
    force: Literal["N", "kN", "lbf"] = "N"
    mass: Literal["kg", "g", "lb"] = "kg"


class ViewSpec(Raw):
    y_axis: Literal["up", "down"] = "up"   # drawing only; the maths does not depend on it


class VertexSpec(Raw):
    vertex: Label          # this vertex's label
    at: Point              # its coordinates in the body's frame
    surface: Label         # label of the surface from this vertex to the next one


class PolygonSpec(Raw):
    outline: Annotated[list[VertexSpec], Field(min_length=3)]


class WorkpieceSpec(Raw):
    mass: Pos
    polygons: Annotated[list[PolygonSpec], Field(min_length=1)]


class FixtureSpec(Raw):
    polygons: Annotated[list[PolygonSpec], Field(min_length=1)]


class ContactSpec(Raw):
    friction: NonNeg
    damage_force: Pos
    touch_speed: Pos | None = None     # length unit / s; None: derived (compiler/synthesis/approach.py)
    brake_time: Pos | None = None      # s; None: from the wrist and reaction_time (approach.py)
    reaction_time: Pos = 0.003         # s: the robot keeps its command this long after a contact
    force_bound: bool = False          # also cap by the predicted landing force (impact.py)


class WristSpec(Raw):
    stiffness: Pos | None = None        # force unit / length unit, x and y; None: 5 N/mm
    angular_stiffness: Pos | None = None  # force unit * length unit / rad; None: stiffness * lever^2
    damping_ratio: Pos = 0.7            # of each axis with the part's mass / inertia


class InitialSpec(Raw):
    pose: Triple
    uncertainty: NonNegTriple


class GoalSpec(Raw):
    marking: list[PairLabel]
    pose: Triple
    tolerance: Annotated[list[Pos], Field(min_length=3, max_length=3)]


class RegionSpec(Raw):
    x: Range
    y: Range
    alpha: Range


class CompileSpec(Raw):
    region: RegionSpec
    grid: Annotated[list[Annotated[int, Field(strict=True, ge=2, le=512)]],
                    Field(min_length=3, max_length=3)]


class TransitionSpec(Raw):
    name: Annotated[str, Field(strict=True, min_length=1)]
    source: list[PairLabel] = Field(alias="from")
    to: list[PairLabel]


class NetSpec(Raw):
    mode: Literal["restrict", "check"] = "restrict"
    places: list[PairLabel] | None = None
    transitions: list[TransitionSpec] | None = None


class TaskSpec(Raw):
    deca_task: Literal[1]
    name: Annotated[str, Field(strict=True, pattern=r"^[A-Za-z0-9_.-]+$")]
    description: str = ""
    units: UnitsSpec
    view: ViewSpec = ViewSpec()
    workpiece: WorkpieceSpec
    fixture: FixtureSpec
    contact: ContactSpec
    wrist: WristSpec = WristSpec()
    lever: Union[Pos, Literal["auto"]] = "auto"
    initial: InitialSpec
    calibration: NonNegTriple = [0.0, 0.0, 0.0]   # half-widths: fixture vs the robot's belief
    goal: GoalSpec
    compile: CompileSpec
    net: NetSpec | None = None

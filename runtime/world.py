"""The plant: a pymunk world built from a task file (robot, compliant wrist, workpiece, fixture).

Units. pymunk is unit-free; deca feeds it mm, kg and s, so inside the space
    length mm, mass kg, time s, velocity mm/s, angle rad,
    force  kg mm / s^2 = 1e-3 N,     torque  kg mm^2 / s^2 = 1e-3 N mm,
    impulse kg mm / s  = 1e-3 N s,   moment of inertia kg mm^2.
Everything that leaves this module is converted back: forces in N, moments in N mm
(_N = 1e-3 below is the conversion). A stiffness in N/m equals kg/s^2 in any length unit,
so the wrist's 5 N/mm is 5000 in pymunk units.

Why the space, the wrist and the arbiters' labels live together: they share per-substep
state (the arbiters copied in the callback, the body's pose snapshot, the surface memo)
that is touched ~1e5 times per simulated second; the labelling of one point is a mixin
(runtime/labels.py) reading that state as attributes, so nothing is passed around in the
hottest loop of a run.

Bodies.
  fixture    static body, the task's fixture polygons split into convex pieces (Poly() would
             otherwise take the convex hull and fill the holes);
  workpiece  dynamic body at frame b (body.position = frame b's origin, body.angle = alpha),
             convex pieces, mass from the task, centre of gravity and moment about it derived
             from task.inertia (about frame b's origin) by the parallel-axis theorem;
  robot      kinematic body, velocity-commanded (setting a position would teleport it);
  wrist      a compliant coupling between the robot's grip frame and frame b: a linear
             spring-damper in x, y and alpha (the small-displacement limit of two orthogonal
             long DampedSprings plus a DampedRotarySpring), evaluated explicitly each substep
             and applied to the workpiece at frame b's origin. Because deca applies it, the
             wrist wrench -- the F/T sensor -- is known exactly, not estimated from impulses.
Zero gravity: the task is planar, as in the paper.

Contacts. Labels come from the arbiters: in every contact point one of point_a / point_b
coincides with a vertex (<= 1e-9 mm); the surface is the labelled edge of the other body whose
outward normal matches the contact normal and that passes through the point. A point where
two vertices meet (corner on corner) takes every pair the contact model finds active there.
Labels closer than MERGE collapse into one (a vertex at the seam of two convex pieces), and a
label stays on for HOLD after its last arbiter so flush contacts do not chatter.
Per-contact normal forces are the solver's accumulated normal impulses (jnAcc) / dt, read
through runtime/pymunk_contacts.py (the one module touching pymunk's private structs).

The robot. World.command(qdot) sets the velocity the robot's servo tracks; with
servo_accel set (mm/s^2, runtime/robot.py sets it) the robot's actual velocity ramps toward
it at that acceleration, in every physics substep -- a velocity servo in continuous time,
whatever the rate at which commands arrive. servo_accel = inf (default) makes the command
take effect at once (scripted motions in tests and the monitor benchmark).

Settings (dt, slop, bias, iterations): see WorldSettings and the convergence test in
tests/test_world.py (chipmunk has no swept collision: the overlap per impact is about
0.2-0.5 v dt, so dt = 2e-5 s keeps it below 0.02 mm up to 2 m/s; slop and bias are
lengths and rates, and their defaults are wrong at the millimetre scale).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from compiler.model import geometry
from compiler.model.contact import ContactModel
from compiler.synthesis.impact import mass_properties, wrist_gains
from compiler.task.records import Task, Wrist

from .labels import ArbiterLabels, truth_marking
from .pymunk_contacts import read_arbiter, shape_key

_N = 1e-3            # N per pymunk force unit (kg mm / s^2)
WORKPIECE, FIXTURE = 1, 2


# the wrist is the task's (task.wrist, compiler/task/records.py): the compiler's force model
# of a landing and this simulator share it; a World may be given another for a study
WristParams = Wrist


@dataclass(frozen=True)
class WorldSettings:
    """Simulation fidelity settings (defaults justified in tests/test_world.py)."""

    dt: float = 2e-5                  # s per physics substep: overlap per impact ~0.2-0.5 v dt
    iterations: int = 10              # solver iterations per substep
    slop: float = 0.002               # mm of overlap the solver tolerates
    bias_rate: float = 300.0          # 1/s: overlap decays as exp(-bias_rate t)
    hold: float = 0.002               # s a contact label stays on after its last arbiter
    merge: float = 0.01               # mm: contact points closer than this are one contact
    truth_tol: float = 0.05           # mm of overlap (h < 0) still counted as contact by truth()
    truth_gap: float = 0.005          # mm of separation (h > 0) still counted as contact
    peak_window: float = 1e-3         # s: contact force for peak_force is averaged over this


@dataclass(frozen=True)
class Sensed:
    """What the plant's sensors report at one instant (all in frame a)."""

    t: float                  # s since reset
    q: tuple                  # workpiece pose (x mm, y mm, alpha rad)
    qdot: tuple               # workpiece velocity dq/dt of frame b (mm/s, mm/s, rad/s)
    q_robot: tuple            # robot grip pose (mm, mm, rad)
    wrench: tuple             # (Fx N, Fy N, Mz N mm) the wrist exerts on the workpiece at
    #                           frame b's origin, mean over the last step() call
    contacts: frozenset       # contact pair labels from the arbiters (with hysteresis)
    contact_forces: dict      # {label: normal force N}, mean over the last step() call
    peak_force: float         # N, largest contact force since reset (see World.peak_force)


class World(ArbiterLabels):
    """A planar pymunk simulation of one task: robot, compliant wrist, workpiece, fixture."""

    def __init__(self, task: Task, dt: float | None = None, iterations: int | None = None,
                 seed: int = 0, wrist: Wrist | None = None,
                 settings: WorldSettings = WorldSettings()):
        if dt is not None or iterations is not None:
            settings = WorldSettings(**{**settings.__dict__,
                                        **({"dt": dt} if dt is not None else {}),
                                        **({"iterations": iterations} if iterations else {})})
        if settings.dt <= 0 or settings.dt > 1e-3:
            raise ValueError(f"dt = {settings.dt} s: expected 0 < dt <= 1e-3")
        self.task = task
        self.settings = s = settings
        self.dt = s.dt
        self.seed = seed
        self.servo_accel = math.inf        # mm/s^2 of the robot's velocity ramp (see above)
        self.model = ContactModel(task)
        self.wrist = task.wrist if wrist is None else wrist
        self._build_space()
        self._build_labels()
        self._wrist_gains()
        self.reset()

    # --- construction -----------------------------------------------------------------
    def _build_space(self):
        task, s = self.task, self.settings
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.iterations = s.iterations
        space.collision_slop = s.slop
        space.collision_bias = math.exp(-s.bias_rate)   # fraction of overlap left after 1 s
        space.damping = 1.0
        mu = float(task.friction)
        self._pieces = []                  # (shape, "w" | "f", polygon, vertex indices)
        for poly in task.fixture.polygons:
            pts = np.array(poly.vertices, float)
            for idx in geometry.convex_decomposition(pts):
                shape = pymunk.Poly(space.static_body, [tuple(p) for p in pts[idx]], radius=0.0)
                shape.friction, shape.elasticity = 1.0, 0.0
                shape.collision_type = FIXTURE
                space.add(shape)
                self._pieces.append((shape, "f", poly, idx))
        # workpiece: centroid and moment about it from the polygons (uniform density)
        pieces, owners = [], []
        for poly in task.workpiece.polygons:
            pts = np.array(poly.vertices, float)
            for idx in geometry.convex_decomposition(pts):
                pieces.append([tuple(p) for p in pts[idx]])
                owners.append((poly, idx))
        cog, moment_cog = mass_properties(task)
        body = pymunk.Body(task.mass, moment_cog)
        body.center_of_gravity = cog
        space.add(body)
        for pts, (poly, idx) in zip(pieces, owners):
            shape = pymunk.Poly(body, pts, radius=0.0)
            shape.friction, shape.elasticity = mu, 0.0   # pair friction = product = mu
            shape.collision_type = WORKPIECE
            space.add(shape)
            self._pieces.append((shape, "w", poly, idx))
        robot = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        space.add(robot)
        space.on_collision(WORKPIECE, FIXTURE, post_solve=self._post_solve)
        self.space, self.body, self.robot = space, body, robot
        self.cog = cog

    def _build_labels(self):
        """Per convex piece (keyed by its chipmunk shape pointer): its labelled vertices and
        the labelled surfaces among its edges, in the body's own frame."""
        self._piece_w, self._piece_f = {}, {}
        for shape, kind, poly, idx in self._pieces:
            pts = np.array(poly.vertices, float)
            normals = geometry.outward_normals(pts)
            n = len(pts)
            verts = [(poly.vertex_labels[i], float(pts[i, 0]), float(pts[i, 1])) for i in idx]
            surfs = []
            for k, i in enumerate(idx):
                j = idx[(k + 1) % len(idx)]
                if j == (i + 1) % n:           # an edge of the polygon, not a diagonal
                    a, c = pts[i], pts[j]
                    surfs.append((poly.surface_labels[i], float(a[0]), float(a[1]),
                                  float(c[0]), float(c[1]),
                                  float(normals[i, 0]), float(normals[i, 1])))
            (self._piece_w if kind == "w" else self._piece_f)[shape_key(shape)] = (verts, surfs)
        self._labels = set(self.model.labels)
        self._memo: dict = {}
        scale = max(abs(c) for b in (self.task.workpiece, self.task.fixture)
                    for poly in b.polygons for v in poly.vertices for c in v)
        self._vtol = 1e-6 * max(scale, 1.0)      # mm: an arbiter point "is" a vertex
        self._cos = math.cos(math.radians(2.0))  # normal match within 2 degrees

    def _wrist_gains(self):
        self._k, self._kr, self._c, self._cr = wrist_gains(self.task, self.wrist)

    # --- the executor's API -------------------------------------------------------------
    def reset(self, q0=None):
        """Put the part and the robot's grip at q0 (default: the task's initial pose), at rest."""
        q0 = tuple(float(v) for v in (self.task.initial_pose if q0 is None else q0))
        for b in (self.body, self.robot):
            b.angle = q0[2]        # angle first: pymunk keeps the centre of gravity fixed
            b.position = (q0[0], q0[1])   # when the angle changes
            b.velocity = (0.0, 0.0)
            b.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(self.body)
        self.t = 0.0
        self._qdot_cmd = (0.0, 0.0, 0.0)   # the robot's actual velocity
        self._qdot_target = (0.0, 0.0, 0.0)
        self._rq = q0
        self._read_body()
        # a part put down in contact (a task that starts in contact) is sensed in it from
        # the start: pymunk makes no arbiter before the first step, and none at all while
        # the gap is exactly 0, so the contacts at q0 count as seen at t = 0 and hold for
        # settings.hold unless a step confirms them (the command's preload does)
        self._last_seen: dict = {lab: 0.0 for lab in self.truth(q0)}   # label -> t of last arbiter
        self._contacts = frozenset(self._last_seen)
        self._forces: dict = {}
        self._wrench = self._wrist_wrench()
        self._wrench_mean = tuple(v * _N for v in self._wrench)
        self._peak = 0.0
        self._win_sum, self._win_n = 0.0, 0
        self._arb: list = []
        self.unlabelled = 0                # arbiter points that matched no labelled pair
        self.max_overlap = 0.0             # mm, deepest arbiter penetration since reset
        self._step_forces: dict = {}
        self._error = None

    def place_robot(self, q):
        """Teleport the robot's grip to q (mm, mm, rad): for setting up a preload after
        reset(), never during a run (the wrist would see a step)."""
        q = tuple(float(v) for v in q)
        self.robot.angle = q[2]
        self.robot.position = q[:2]
        self._rq = q

    def command(self, qdot):
        """Robot velocity target (mm/s, mm/s, rad/s) in frame a, held until the next command;
        reached at once, or at servo_accel (the rotation weighted by the lever)."""
        qdot = tuple(float(v) for v in qdot)
        if len(qdot) != 3 or not all(math.isfinite(v) for v in qdot):
            raise ValueError(f"command needs 3 finite numbers, got {qdot}")
        self._qdot_target = qdot
        if not math.isfinite(self.servo_accel):
            self._set_robot_velocity(qdot)

    @property
    def robot_velocity(self) -> tuple:
        """The robot's actual velocity (mm/s, mm/s, rad/s), which ramps toward the command."""
        return self._qdot_cmd

    def _set_robot_velocity(self, qdot):
        self._qdot_cmd = qdot
        self.robot.velocity = qdot[:2]
        self.robot.angular_velocity = qdot[2]

    def _ramp(self, dt):
        """One substep of the servo: move the velocity toward the target by at most
        servo_accel * dt in the norm ||(vx, vy, l w)|| of the command's speed."""
        cur, tgt = self._qdot_cmd, self._qdot_target
        lev = self.task.lever
        dx, dy, dw = tgt[0] - cur[0], tgt[1] - cur[1], (tgt[2] - cur[2]) * lev
        norm = math.sqrt(dx * dx + dy * dy + dw * dw)
        step = self.servo_accel * dt
        if norm <= step:
            self._set_robot_velocity(tgt)
        else:
            f = step / norm
            self._set_robot_velocity((cur[0] + dx * f, cur[1] + dy * f, cur[2] + dw * f / lev))

    def step(self, duration: float):
        """Advance by duration (s), in substeps of dt (at least one)."""
        n = max(1, int(round(duration / self.dt)))
        acc_w = [0.0, 0.0, 0.0]
        acc_f: dict = {}
        for _ in range(n):
            w = self._substep(self.dt)
            acc_w[0] += w[0]
            acc_w[1] += w[1]
            acc_w[2] += w[2]
            for lab, jn in self._step_forces.items():
                acc_f[lab] = acc_f.get(lab, 0.0) + jn
        T = n * self.dt
        self._wrench_mean = (acc_w[0] / n * _N, acc_w[1] / n * _N, acc_w[2] / n * _N)
        self._forces = {lab: j / T * _N for lab, j in acc_f.items()}
        hold = self.settings.hold
        self._contacts = frozenset(lab for lab, ts in self._last_seen.items()
                                   if self.t - ts <= hold + 1e-12)

    def sense(self) -> Sensed:
        forces = {lab: f for lab, f in self._forces.items()}
        for lab in self._contacts:
            forces.setdefault(lab, 0.0)
        vx, vy, w = self._bv
        gx, gy = self._g_off
        return Sensed(t=self.t, q=self.q, qdot=(vx + w * gy, vy - w * gx, w), q_robot=self._rq, wrench=self._wrench_mean,
                      contacts=self._contacts, contact_forces=forces, peak_force=self.peak_force)

    @property
    def q(self) -> tuple:
        b = self.body
        return (b.position.x, b.position.y, b.angle)

    @property
    def peak_force(self) -> float:
        """N: the largest contact force since reset, each arbiter's force (normal and
        friction) averaged over peak_window. A rigid-body impact's instantaneous force is
        1/dt-dependent; its mean over a fixed window is not."""
        return self._peak

    def truth(self, q=None, tol: float | None = None) -> frozenset:
        """Ground-truth marking from the geometry at the part's pose (contact model, eq. 6-7),
        with -tol <= h <= truth_gap: tol (default settings.truth_tol) allows a few times the
        simulation's overlap, truth_gap (2.5x the slop) the solver's resting jitter."""
        q = self.q if q is None else q
        st = self.settings
        return truth_marking(self.model, q, st.truth_tol if tol is None else tol, st.truth_gap)

    # --- internals ----------------------------------------------------------------------
    def _read_body(self):
        """Snapshot the part's state once per substep (pymunk property reads cost ~1 us)."""
        b = self.body
        p, v = b.position, b.velocity
        a = b.angle
        self._bp = (p.x, p.y, a)
        self._bv = (v.x, v.y, b.angular_velocity)
        c, s = math.cos(a), math.sin(a)
        self._cs = (c, s)
        gx, gy = self.cog
        self._g_off = (c * gx - s * gy, s * gx + c * gy)     # R cog: frame b -> cog

    def _wrist_wrench(self):
        """Wrist force/torque on the part in pymunk units, at frame b's origin."""
        x, y, a = self._bp
        vx, vy, w = self._bv
        gx, gy = self._g_off
        # velocity of frame b's origin: v_cog + w x (origin - cog), origin - cog = -R cog
        vox, voy = vx + w * gy, vy - w * gx
        rx, ry, ra = self._rq
        rvx, rvy, rw = self._qdot_cmd
        fx = self._k * (rx - x) + self._c * (rvx - vox)
        fy = self._k * (ry - y) + self._c * (rvy - voy)
        mz = self._kr * (ra - a) + self._cr * (rw - w)
        return fx, fy, mz

    def _substep(self, dt):
        if self._qdot_cmd != self._qdot_target:
            self._ramp(dt)
        b = self.body
        fx, fy, mz = self._wrist_wrench()
        gx, gy = self._g_off
        b.force = (fx, fy)                        # at the cog, plus the moment of applying
        b.torque = mz - gx * fy + gy * fx         # it at frame b's origin: (-R cog) x F
        self._arb = []
        self.space.step(dt)
        if self._error is not None:
            err, self._error = self._error, None
            raise RuntimeError("contact callback failed") from err
        self.t += dt
        rq, qd = self._rq, self._qdot_cmd         # the kinematic robot: p += v dt
        self._rq = (rq[0] + qd[0] * dt, rq[1] + qd[1] * dt, rq[2] + qd[2] * dt)
        self._read_body()
        self._step_forces = {}
        if self._arb:
            self._label_arbiters()
        return fx, fy, mz

    def _post_solve(self, arbiter, space, data):
        # Arbiters are transient: copy what is needed now (runtime/pymunk_contacts.py).
        # Exceptions raised in a pymunk callback are swallowed: keep the first, re-raise it.
        try:
            ka, kb, nx, ny, pts = read_arbiter(arbiter)
            if ka in self._piece_w:
                wp, fp, sign = self._piece_w[ka], self._piece_f[kb], 1.0
                cs = pts
            else:
                wp, fp, sign = self._piece_w[kb], self._piece_f[ka], -1.0
                cs = [(r2x, r2y, r1x, r1y, jn, jt) for r1x, r1y, r2x, r2y, jn, jt in pts]
            self._arb.append((sign * nx, sign * ny, wp, fp, cs))
        except Exception as exc:  # pragma: no cover - surfaced by _substep
            self._error = self._error or exc

    def _label_arbiters(self):
        c, s = self._cs
        px, py = self._bp[0], self._bp[1]
        seen, where, orphans = {}, [], []
        peak = 0.0
        gx, gy = px + self._g_off[0], py + self._g_off[1]
        for nx, ny, wp, fp, cs in self._arb:
            sn = st = 0.0
            for rwx, rwy, rfx, rfy, j, jt in cs:
                pa = (gx + rwx, gy + rwy)      # on the workpiece (its cog + r)
                pb = (rfx, rfy)                # on the fixture (static body at the origin)
                ov = (pa[0] - pb[0]) * nx + (pa[1] - pb[1]) * ny
                if ov > self.max_overlap:
                    self.max_overlap = ov
                sn += j
                st += jt
                labs = self._label_point(wp, fp, pa, pb, nx, ny, c, s, px, py)
                if not labs:
                    orphans.append((pa, j))
                for lab in labs:
                    seen[lab] = seen.get(lab, 0.0) + j
                    where.append((pa, lab))
            peak = max(peak, math.hypot(sn, st))
        # a point that matched no pair (a vertex on the seam between two convex pieces
        # touches the seam's diagonal) merges into a labelled contact within `merge` mm
        merge = self.settings.merge
        for pa, j in orphans:
            near = [lab for pw, lab in where if math.hypot(pw[0] - pa[0], pw[1] - pa[1]) <= merge]
            if near:
                seen[near[0]] += j
            else:
                self.unlabelled += 1
        self._step_forces = seen
        for lab in seen:
            self._last_seen[lab] = self.t
        # peak: largest arbiter impulse per substep, averaged over a window
        self._win_sum += peak
        self._win_n += 1
        if self._win_n * self.dt >= self.settings.peak_window - 1e-12:
            self._peak = max(self._peak, self._win_sum / (self._win_n * self.dt) * _N)
            self._win_sum, self._win_n = 0.0, 0

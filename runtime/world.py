"""The plant: a pymunk world built from a task file (robot, compliant wrist, workpiece, fixture).

Units. pymunk is unit-free; deca feeds it mm, kg and s, so inside the space
    length mm, mass kg, time s, velocity mm/s, angle rad,
    force  kg mm / s^2 = 1e-3 N,     torque  kg mm^2 / s^2 = 1e-3 N mm,
    impulse kg mm / s  = 1e-3 N s,   moment of inertia kg mm^2.
Everything that leaves this module is converted back: forces in N, moments in N mm
(_N = 1e-3 below is the conversion). A stiffness in N/m equals kg/s^2 in any length unit,
so the wrist's 5 N/mm is 5000 in pymunk units.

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
Per-contact normal forces are the solver's accumulated normal impulses (jnAcc) / dt.

Settings (dt, slop, bias, iterations): see WorldSettings and the convergence test in
tests/test_world.py; DESIGN.md has the measurements they start from.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk

from compiler import geometry
from compiler.contact import ContactModel
from compiler.model import Task

_N = 1e-3            # N per pymunk force unit (kg mm / s^2)
WORKPIECE, FIXTURE = 1, 2


@dataclass(frozen=True)
class WristParams:
    """The compliant wrist between the robot and frame b of the workpiece."""

    stiffness: float = 5.0            # N/mm, in x and y
    angular_stiffness: float | None = None  # N mm/rad; None: stiffness * lever^2
    damping_ratio: float = 0.7        # of each axis with the part's mass / inertia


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
    qdot: tuple               # workpiece velocity (mm/s, mm/s, rad/s)
    q_robot: tuple            # robot grip pose (mm, mm, rad)
    wrench: tuple             # (Fx N, Fy N, Mz N mm) the wrist exerts on the workpiece at
    #                           frame b's origin, mean over the last step() call
    contacts: frozenset       # contact pair labels from the arbiters (with hysteresis)
    contact_forces: dict      # {label: normal force N}, mean over the last step() call
    peak_force: float         # N, largest contact force since reset (see World.peak_force)


class World:
    """A planar pymunk simulation of one task: robot, compliant wrist, workpiece, fixture."""

    def __init__(self, task: Task, dt: float | None = None, iterations: int | None = None,
                 seed: int = 0, wrist: WristParams = WristParams(),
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
        self.rng = np.random.default_rng(seed)
        self.model = ContactModel(task)
        self.wrist = wrist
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
        for poly in task.fixture.polygons:
            pts = np.array(poly.vertices, float)
            for idx in geometry.convex_decomposition(pts):
                shape = pymunk.Poly(space.static_body, [tuple(p) for p in pts[idx]], radius=0.0)
                shape.friction, shape.elasticity = 1.0, 0.0
                shape.collision_type = FIXTURE
                space.add(shape)
        # workpiece: centroid and moment about it from the polygons (uniform density)
        area, cx, cy = 0.0, 0.0, 0.0
        pieces = []
        for poly in task.workpiece.polygons:
            pts = np.array(poly.vertices, float)
            a = geometry.signed_area(pts)
            x, y = pts[:, 0], pts[:, 1]
            xn, yn = np.roll(x, -1), np.roll(y, -1)
            cr = x * yn - xn * y
            cx += float(np.sum((x + xn) * cr)) / 6.0
            cy += float(np.sum((y + yn) * cr)) / 6.0
            area += a
            for idx in geometry.convex_decomposition(pts):
                pieces.append([tuple(p) for p in pts[idx]])
        cog = (cx / area, cy / area)
        moment_cog = task.inertia - task.mass * (cog[0] ** 2 + cog[1] ** 2)
        body = pymunk.Body(task.mass, moment_cog)
        body.center_of_gravity = cog
        space.add(body)
        for pts in pieces:
            shape = pymunk.Poly(body, pts, radius=0.0)
            shape.friction, shape.elasticity = mu, 0.0   # pair friction = product = mu
            shape.collision_type = WORKPIECE
            space.add(shape)
        robot = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        space.add(robot)
        space.on_collision(WORKPIECE, FIXTURE, post_solve=self._post_solve)
        self.space, self.body, self.robot = space, body, robot
        self.cog = cog

    def _build_labels(self):
        """Vertex and surface tables of both bodies, in their own frames."""
        def tables(b):
            verts, surfs = [], []
            for poly in b.polygons:
                pts = np.array(poly.vertices, float)
                normals = geometry.outward_normals(pts)
                for i, lab in enumerate(poly.vertex_labels):
                    verts.append((lab, float(pts[i, 0]), float(pts[i, 1])))
                for i, lab in enumerate(poly.surface_labels):
                    a, c = pts[i], pts[(i + 1) % len(pts)]
                    surfs.append((lab, float(a[0]), float(a[1]), float(c[0]), float(c[1]),
                                  float(normals[i, 0]), float(normals[i, 1])))
            return verts, surfs
        self._wv, self._ws = tables(self.task.workpiece)
        self._fv, self._fs = tables(self.task.fixture)
        self._labels = set(self.model.labels)
        scale = max(abs(c) for _, *xy in self._wv + self._fv for c in xy)
        self._vtol = 1e-6 * max(scale, 1.0)      # mm: an arbiter point "is" a vertex
        self._cos = math.cos(math.radians(2.0))  # normal match within 2 degrees

    def _wrist_gains(self):
        w, task = self.wrist, self.task
        k = w.stiffness * 1e3                               # N/mm -> kg/s^2
        kr = (w.angular_stiffness if w.angular_stiffness is not None
              else w.stiffness * task.lever ** 2) * 1e3      # N mm/rad -> kg mm^2/s^2
        inertia = task.inertia                               # about the grip (frame b)
        self._k, self._kr = k, kr
        self._c = 2.0 * w.damping_ratio * math.sqrt(k * task.mass)
        self._cr = 2.0 * w.damping_ratio * math.sqrt(kr * inertia)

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
        self._qdot_cmd = (0.0, 0.0, 0.0)
        self._last_seen: dict = {}         # label -> t of last arbiter
        self._contacts = frozenset()
        self._forces: dict = {}
        self._wrench = self._wrist_wrench()
        self._wrench_mean = tuple(v * _N for v in self._wrench)
        self._peak = 0.0
        self._win_sum, self._win_n = 0.0, 0
        self._arb: list = []
        self.unlabelled = 0                # arbiter points that matched no labelled pair
        self.max_overlap = 0.0             # mm, deepest arbiter penetration since reset
        self._step_forces: dict = {}

    def command(self, qdot):
        """Robot velocity (mm/s, mm/s, rad/s) in frame a, held until the next command."""
        qdot = tuple(float(v) for v in qdot)
        if len(qdot) != 3 or not all(math.isfinite(v) for v in qdot):
            raise ValueError(f"command needs 3 finite numbers, got {qdot}")
        self._qdot_cmd = qdot
        self.robot.velocity = qdot[:2]
        self.robot.angular_velocity = qdot[2]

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
        b, r = self.body, self.robot
        forces = {lab: f for lab, f in self._forces.items()}
        for lab in self._contacts:
            forces.setdefault(lab, 0.0)
        return Sensed(t=self.t, q=self.q, qdot=(b.velocity.x, b.velocity.y, b.angular_velocity),
                      q_robot=(r.position.x, r.position.y, r.angle), wrench=self._wrench_mean,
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
    def _wrist_wrench(self):
        """Wrist force/torque on the part in pymunk units, at frame b's origin."""
        b, r = self.body, self.robot
        p, pr = b.position, r.position
        v = b.velocity_at_world_point(p)
        fx = self._k * (pr.x - p.x) + self._c * (r.velocity.x - v.x)
        fy = self._k * (pr.y - p.y) + self._c * (r.velocity.y - v.y)
        mz = self._kr * (r.angle - b.angle) + self._cr * (r.angular_velocity - b.angular_velocity)
        return fx, fy, mz

    def _substep(self, dt):
        b = self.body
        fx, fy, mz = self._wrist_wrench()
        b.apply_force_at_world_point((fx, fy), b.position)
        b.torque += mz
        self._arb = []
        self.space.step(dt)
        self.t += dt
        self._step_forces = {}
        if self._arb:
            self._label_arbiters()
        return fx, fy, mz

    def _post_solve(self, arbiter, space, data):
        # arbiters are transient: copy what is needed now
        n = arbiter.normal
        raw = arbiter._arbiter
        pts = arbiter.contact_point_set.points
        jn = [raw.contacts[i].jnAcc for i in range(raw.count)] if raw.count == len(pts) else \
            [abs(arbiter.total_impulse.dot(n)) / max(len(pts), 1)] * len(pts)
        imp = arbiter.total_impulse
        for c in pts:
            if -c.distance > self.max_overlap:
                self.max_overlap = -c.distance
        self._arb.append(((n.x, n.y), [((c.point_a.x, c.point_a.y), (c.point_b.x, c.point_b.y))
                                       for c in pts], jn, math.hypot(imp.x, imp.y)))

    def _label_arbiters(self):
        b = self.body
        c, s = math.cos(b.angle), math.sin(b.angle)
        px, py = b.position.x, b.position.y
        seen = {}
        peak = 0.0
        for (nx, ny), points, jn, jtot in self._arb:
            peak = max(peak, jtot)
            for (pa, pb), j in zip(points, jn):
                labs = self._label_point(pa, pb, nx, ny, c, s, px, py)
                if not labs:
                    self.unlabelled += 1
                for lab in labs:
                    seen[lab] = seen.get(lab, 0.0) + j
        self._step_forces = seen
        for lab in seen:
            self._last_seen[lab] = self.t
        # peak: largest arbiter impulse per substep, averaged over a window
        self._win_sum += peak
        self._win_n += 1
        if self._win_n * self.dt >= self.settings.peak_window - 1e-12:
            self._peak = max(self._peak, self._win_sum / (self._win_n * self.dt) * _N)
            self._win_sum, self._win_n = 0.0, 0

    def _label_point(self, pa, pb, nx, ny, c, s, px, py):
        """Labels for one contact point; pa on the workpiece, pb on the fixture, normal a->b."""
        tol = self._vtol
        wv = fv = None
        # workpiece vertex? (pa, in frame b)
        dx, dy = pa[0] - px, pa[1] - py
        bx, by = c * dx + s * dy, -s * dx + c * dy
        for lab, vx, vy in self._wv:
            if abs(vx - bx) <= tol and abs(vy - by) <= tol:
                wv = lab
                break
        for lab, vx, vy in self._fv:
            if abs(vx - pb[0]) <= tol and abs(vy - pb[1]) <= tol:
                fv = lab
                break
        if wv is not None and fv is not None:          # corner on corner: ask the geometry
            return self._corner_labels(wv, fv)
        out = []
        if wv is not None:   # on a fixture surface whose outward normal is -n
            lab = self._surface(self._fs, pa[0], pa[1], -nx, -ny)
            if lab is not None and f"{wv}-{lab}" in self._labels:
                out.append(f"{wv}-{lab}")
        elif fv is not None:  # on a workpiece surface whose outward normal is +n (in frame b)
            mx, my = c * nx + s * ny, -s * nx + c * ny
            qx, qy = pb[0] - px, pb[1] - py
            lab = self._surface(self._ws, c * qx + s * qy, -s * qx + c * qy, mx, my)
            if lab is not None and f"{fv}-{lab}" in self._labels:
                out.append(f"{fv}-{lab}")
        return out

    def _surface(self, surfs, x, y, nx, ny):
        best, bd = None, self.settings.merge + 0.05
        for lab, ax, ay, bx, by, sx, sy in surfs:
            if sx * nx + sy * ny < self._cos:
                continue
            ux, uy = bx - ax, by - ay
            L2 = ux * ux + uy * uy
            t = ((x - ax) * ux + (y - ay) * uy) / L2
            t = min(1.0, max(0.0, t))
            d = math.hypot(ax + t * ux - x, ay + t * uy - y)
            if d < bd:
                best, bd = lab, d
        return best

    def _corner_labels(self, wv, fv):
        cands = [lab for lab in self.model.labels
                 if lab.split("-", 1)[0] in (wv, fv)]
        idx = [self.model.index[lab] for lab in cands]
        st = self.settings
        act = _loose_active(self.model, self.q, st.truth_tol, idx, st.truth_gap)
        return [lab for lab, a in zip(cands, act) if a]


def _loose_active(model: ContactModel, q, tol_h, idx=None, gap=None):
    """ContactModel.active with tolerances sized for a simulation: -tol_h <= h <= gap (mm)."""
    gap = tol_h if gap is None else gap
    ev = model.evaluate(np.asarray(q, float)[None], None if idx is None else np.asarray(idx))
    h, t, cone = ev["h"][0], ev["t"][0], ev["cone"][0]
    lengths = np.concatenate([model.w_len, model.f_len])
    L = lengths if idx is None else lengths[np.asarray(idx)]
    tt = tol_h / L
    return (h >= -tol_h) & (h <= gap) & (t >= -tt) & (t <= 1 + tt) & (cone >= -1e-3)


def truth_marking(model: ContactModel, q, tol_h: float, gap: float | None = None) -> frozenset:
    act = _loose_active(model, q, tol_h, None, gap)
    return frozenset(model.labels[i] for i in np.flatnonzero(act))

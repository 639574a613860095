"""The exported C rule, built and called from Python: the tests' replay, `deca run
--controller table-c` and the decision benchmark.

build() compiles an export's deca_tables.c with the harness (csrc/deca_harness.c) into a
shared library, cached by the SHA-256 of the sources and flags (~/.cache/deca/c, or
$DECA_CACHE); Rule is the library with its structs; CController is the rule behind the
NetController interface (decide, expected, reset, events, localiser), so that the
simulation loop runs it as it runs the Python executor.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from compiler.errors import DecaError
from runtime.records import Decision, _decision

from .emit import _csrc

CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off")
SANITIZE = ("-fsanitize=address,undefined", "-fno-omit-frame-pointer",
            "-fno-sanitize-recover=all")
STATUS = {0: "ok", 1: "clamped", 2: "no_command", 3: "bad_input"}


class BuildError(DecaError):
    """The export would not compile, or there is no compiler: one line for the CLI."""


def compiler() -> str | None:
    """The C compiler to use ($CC, else cc / gcc / clang on PATH), None if none."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return name
    return None


def cache_dir() -> Path:
    root = os.environ.get("DECA_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "deca" / "c"


def _flags(sanitize: bool, extra=()) -> list:
    return list(CFLAGS) + ["-fPIC", "-shared"] + (list(SANITIZE) if sanitize else []) + list(extra)


def _library(key: str) -> Path:
    return cache_dir() / key / "libdeca.so"


def build(files: dict, sanitize: bool = False, extra=(), key: str | None = None) -> Path:
    """The shared library of an export (files: name -> text, as export.write.Export has
    them), compiled once per content and flags (or per `key`, when the caller has one that
    names the content: c_controller's)."""
    cc = compiler()
    if cc is None:
        raise BuildError("no C compiler found (set CC)")
    flags = _flags(sanitize, extra)
    harness = _csrc("deca_harness.c")
    if key is None:
        key = hashlib.sha256("\0".join([files["deca_tables.h"], files["deca_tables.c"],
                                        harness, cc, *flags]).encode()).hexdigest()[:24]
    out = _library(key)
    if out.exists():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
        t = Path(tmp)
        for name in ("deca_tables.h", "deca_tables.c"):
            (t / name).write_text(files[name], encoding="utf-8")
        (t / "deca_harness.c").write_text(harness, encoding="utf-8")
        cmd = [cc, *flags, "deca_tables.c", "deca_harness.c", "-lm", "-o", "libdeca.so"]
        run = subprocess.run(cmd, cwd=t, capture_output=True, text=True)
        if run.returncode != 0:
            raise BuildError(f"{' '.join(cmd)} failed:\n{run.stderr[-4000:]}")
        os.replace(t / "libdeca.so", out)
    return out


def _structs(words: int):
    class Marking(ctypes.Structure):
        _fields_ = [("bits", ctypes.c_uint32 * words)]

    class Observation(ctypes.Structure):
        _fields_ = [("marking", Marking), ("q", ctypes.c_double * 3), ("t", ctypes.c_double),
                    ("wrench", ctypes.c_double * 3)]

    class Command(ctypes.Structure):
        _fields_ = [("qdot", ctypes.c_double * 3), ("transition", ctypes.c_int),
                    ("mode", ctypes.c_int)]

    class Config(ctypes.Structure):
        _fields_ = [("speed", ctypes.c_double), ("lead", ctypes.c_double),
                    ("backoff", ctypes.c_double), ("regain", ctypes.c_double),
                    ("box", ctypes.c_double * 3)]
    return Marking, Observation, Command, Config


class Rule:
    """A built export: its functions with their signatures, and the pair and name tables."""

    def __init__(self, library: Path, n_pairs: int, words: int):
        self.path = Path(library)
        self.lib = lib = ctypes.CDLL(str(library))
        self.Marking, self.Observation, self.Command, self.Config = _structs(words)
        self.words, self.n_pairs = words, n_pairs
        P = ctypes.POINTER
        lib.deca_state_size.restype = ctypes.c_ulong
        lib.deca_init.argtypes = [ctypes.c_void_p, P(self.Config)]
        lib.deca_reset.argtypes = [ctypes.c_void_p]
        lib.deca_reset.restype = None
        lib.deca_decide.argtypes = [ctypes.c_void_p, P(self.Observation), P(self.Command)]
        lib.deca_replay.argtypes = [ctypes.c_void_p, P(self.Observation), ctypes.c_long,
                                    P(self.Command), P(ctypes.c_int)]
        lib.deca_replay.restype = None
        lib.deca_time_stream.argtypes = [ctypes.c_void_p, P(self.Observation), ctypes.c_long,
                                         ctypes.c_int, P(ctypes.c_double), P(self.Command),
                                         P(ctypes.c_int)]
        lib.deca_time_stream.restype = None
        lib.deca_event.argtypes = [ctypes.c_void_p, ctypes.c_int]
        lib.deca_event.restype = ctypes.c_ulong
        lib.deca_estimate.argtypes = [ctypes.c_void_p, P(ctypes.c_double), P(ctypes.c_double)]
        lib.deca_estimate.restype = None
        lib.deca_correct.argtypes = [ctypes.c_void_p, P(ctypes.c_double), P(ctypes.c_double)]
        lib.deca_correct.restype = None
        lib.deca_covariance.argtypes = [ctypes.c_void_p, P(ctypes.c_double), P(ctypes.c_double)]
        lib.deca_covariance.restype = None
        for f in ("deca_pair_name", "deca_transition_name", "deca_mode_name", "deca_event_name"):
            getattr(lib, f).restype = ctypes.c_char_p
            getattr(lib, f).argtypes = [ctypes.c_int]
        self.state_size = int(lib.deca_state_size())
        self.labels = [lib.deca_pair_name(i).decode() for i in range(n_pairs)]
        self.index = {lab: i for i, lab in enumerate(self.labels)}
        self.modes = {}
        k = 0
        while (name := lib.deca_mode_name(k)) is not None:
            self.modes[k] = name.decode()
            k += 1
        self.event_names = []
        while (name := lib.deca_event_name(len(self.event_names))) is not None:
            self.event_names.append(name.decode())
        self.transitions = {}

    def transition(self, k: int):
        if k < 0:
            return None
        name = self.transitions.get(k)
        if name is None:
            name = self.transitions[k] = self.lib.deca_transition_name(k).decode()
        return name

    def new_state(self):
        return ctypes.create_string_buffer(self.state_size)

    def marking(self, marking):
        m = self.Marking()
        for p in marking:
            i = self.index[p]
            m.bits[i >> 5] |= 1 << (i & 31)
        return m

    def observation(self, obs):
        o = self.Observation()
        o.marking = self.marking(obs.marking)
        o.q[0], o.q[1], o.q[2] = (float(v) for v in obs.q)
        o.t = float(obs.t)
        o.wrench[0], o.wrench[1], o.wrench[2] = (float(v) for v in obs.wrench)
        return o

    def observations(self, stream):
        arr = (self.Observation * len(stream))()
        for k, obs in enumerate(stream):
            arr[k] = self.observation(obs)
        return arr

    def decision(self, cmd) -> Decision:
        return _decision((cmd.qdot[0], cmd.qdot[1], cmd.qdot[2]),
                         self.transition(cmd.transition), self.modes[cmd.mode])


def _sizes(head: str) -> tuple:
    """(pairs, marking words) of an export's deca_tables.h."""
    return (int(head.split("#define DECA_N_PAIRS ")[1].split()[0]),
            int(head.split("#define DECA_MARKING_WORDS ")[1].split()[0]))


def load_rule(files: dict, sanitize: bool = False) -> Rule:
    """Build (or reuse) an export's library and load it."""
    return Rule(build(files, sanitize=sanitize), *_sizes(files["deca_tables.h"]))


_RULES: dict = {}


_EXPORTER: list = []


def _exporter_digest() -> str:
    """SHA-256 of the Python that writes an export's numbers (export/, runtime/, compiler/):
    the exported constants (tolerances, margins, the entry's and the seat's) are read from
    those modules, so a cached rule is rebuilt when any of them changes."""
    if not _EXPORTER:
        root = Path(__file__).resolve().parents[1]
        h = hashlib.sha256()
        for pkg in ("export", "runtime", "compiler"):
            for f in sorted((root / pkg).rglob("*.py")):
                h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes() + b"\0")
        _EXPORTER.append(h.hexdigest())
    return _EXPORTER[0]


def table_rule(tables, setup, precision: str = "float32", storage: str = "dense") -> Rule:
    """The C rule of a loaded table file, built once per (file content, precision, storage,
    rule sources, compiler) into the cache: the export's text is written only to build it."""
    from .emit import RULE_SOURCES
    from .write import build_export, file_sha256
    path = Path(tables.file.path)
    stat = path.stat()
    memo = (str(path), stat.st_mtime_ns, stat.st_size, precision, storage)
    rule = _RULES.get(memo)
    if rule is not None:
        return rule
    cc = compiler()
    if cc is None:
        raise BuildError("no C compiler found (set CC): --controller table-c builds the "
                         "exported C rule")
    sources = "\0".join(_csrc(n) for n in (*RULE_SOURCES, "deca_api.h", "deca_harness.c"))
    key = hashlib.sha256("\0".join([file_sha256(path), precision, storage, sources, cc,
                                    _exporter_digest(), *_flags(False)]).encode())
    key = key.hexdigest()[:24]
    lib, meta = _library(key), _library(key).with_name("sizes.txt")
    if lib.exists() and meta.exists():
        n_pairs, words = (int(v) for v in meta.read_text().split())
    else:
        files = build_export(tables, setup, precision, storage).files
        n_pairs, words = _sizes(files["deca_tables.h"])
        build(files, key=key)
        meta.write_text(f"{n_pairs} {words}\n")
    rule = _RULES[memo] = Rule(lib, n_pairs, words)
    return rule


def c_controller(setup, speed: float, lead: float, box) -> "CController":
    """`--controller table-c`: the exported C rule (float32, dense: the tables exactly)
    with the Python executor's defaults for back-off and regain."""
    from runtime.executor import BACKOFF, REGAIN, Plan
    tables = setup.tables
    return CController(table_rule(tables, setup), Plan.of(tables), speed, lead=lead,
                       backoff=BACKOFF, regain=REGAIN, box=box)


class _LocaliserView:
    """What the simulation loop and a pose-using monitor read of the C rule's estimate
    (runtime/localise.py's correct, covariance, to_corrected, estimate, events)."""

    def __init__(self, ctl):
        self._ctl = ctl

    def _e(self):
        e, sigma = (ctypes.c_double * 3)(), (ctypes.c_double * 3)()
        self._ctl.rule.lib.deca_estimate(self._ctl.state, e, sigma)
        return tuple(e), tuple(sigma)

    @property
    def estimate(self):
        return self._e()[0]

    @property
    def sigma(self):
        return self._e()[1]

    def correct(self, q_bel):
        out = (ctypes.c_double * 3)()
        self._ctl.rule.lib.deca_correct(self._ctl.state, (ctypes.c_double * 3)(*q_bel), out)
        return tuple(out)

    def to_corrected(self, v):
        from runtime.calibration import rotate
        return rotate(-self.estimate[2], v)

    def covariance(self, q):
        out = (ctypes.c_double * 9)()
        self._ctl.rule.lib.deca_covariance(self._ctl.state, (ctypes.c_double * 3)(*q), out)
        return [list(out[0:3]), list(out[3:6]), list(out[6:9])]

    @property
    def events(self):
        """Every localise_ count, zeros included (as runtime/localise.py reports them)."""
        lib, state = self._ctl.rule.lib, self._ctl.state
        return {name: int(lib.deca_event(state, k))
                for k, name in enumerate(self._ctl.rule.event_names)
                if name.startswith("localise_")}


class CController:
    """The exported C rule as a controller of the simulation loop (runtime/run.py)."""

    name = "table-c"
    on_net = True                 # judged as a net controller (dead ends are outcomes)

    def __init__(self, rule: Rule, plan, speed: float, lead: float = 0.0,
                 backoff: float = 0.02, regain: float = 0.05, box=(0.0, 0.0, 0.0)):
        self.rule, self.plan = rule, plan
        self.state = rule.new_state()
        cfg = rule.Config(float(speed), float(lead), float(backoff), float(regain),
                          (ctypes.c_double * 3)(*(float(b) for b in box)))
        if rule.lib.deca_init(self.state, ctypes.byref(cfg)) != 0:
            raise ValueError(f"the C rule refused its configuration (speed {speed} mm/s, "
                             f"lead {lead} s, box {tuple(box)})")
        self._cmd = rule.Command()
        self.last_status = 0
        self.localiser = _LocaliserView(self) if any(float(b) > 0.0 for b in box) else None

    def reset(self):
        self.rule.lib.deca_reset(self.state)

    def expected(self, marking):
        tname = self.plan.policy.get(marking)
        return None if tname is None else self.plan.targets.get(tname)

    def decide(self, obs) -> Decision:
        o = self.rule.observation(obs)
        self.last_status = self.rule.lib.deca_decide(self.state, ctypes.byref(o),
                                                     ctypes.byref(self._cmd))
        return self.rule.decision(self._cmd)

    def all_events(self) -> dict:
        lib, out = self.rule.lib, {}
        for k, name in enumerate(self.rule.event_names):
            n = int(lib.deca_event(self.state, k))
            if n:
                out[name] = n
        return out

    @property
    def events(self) -> dict:
        return {k: v for k, v in self.all_events().items() if not k.startswith("localise_")}

    def replay(self, stream):
        """(decisions, statuses) of a stream of Observations, in one C call."""
        n = len(stream)
        obs, out, st = self.rule.observations(stream), (self.rule.Command * n)(), (ctypes.c_int * n)()
        self.rule.lib.deca_replay(self.state, obs, n, out, st)
        return [self.rule.decision(c) for c in out], list(st)

    def time_decisions(self, stream, repeats: int = 3) -> np.ndarray:
        """ns per decision of a stream, each the fastest of `repeats` from the same state."""
        n = len(stream)
        obs = self.rule.observations(stream)
        ns, out, st = (ctypes.c_double * n)(), (self.rule.Command * n)(), (ctypes.c_int * n)()
        self.rule.lib.deca_time_stream(self.state, obs, n, int(repeats), ns, out, st)
        return np.frombuffer(ns, dtype=np.float64).copy()

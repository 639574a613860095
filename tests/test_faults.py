"""Sensor faults (runtime/faults.py): the FaultySensor's rates, delay and seeding; runs on the
dual peg under harsh faults end with one of the Judge's causes, reproducibly; deca run
--misread reports the fault counters."""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from deca.cli import main
from runtime.faults import FaultySensor, SensorFaults
from runtime.outcome import Judge
from runtime.run import LatencyConfig, RunConfig, run_insertion
from runtime.tableset import TableSet
from runtime.world import Sensed

N = 10_000
TICK = 1e-3
MARKINGS = [frozenset(), frozenset({"a-1"}), frozenset({"b-2"}), frozenset({"a-1", "b-2"})]
CAUSES = {"success", "damage", "left_workspace", "dead_end", "jam", "timeout"}
TABLE_LATENCY = 2e-5        # s, fixed: reproducible runs (as in test_insertion.py)


def sample(k: int) -> Sensed:
    t = k * TICK
    return Sensed(t=t, q=(float(k), 2.0 * k, 0.0), qdot=(0.0, 0.0, 0.0), q_robot=(0.0, 0.0, 0.0),
                  wrench=(0.0, 0.0, 0.0), contacts=frozenset(), contact_forces={},
                  peak_force=0.0)


def stream(sensor, n=N):
    return [sensor.filter_sample(sample(k)) for k in range(n)]


def within_3_sigma(count, n, p):
    return abs(count - n * p) <= 3.0 * math.sqrt(n * p * (1.0 - p))


# --- the FaultySensor ---------------------------------------------------------------------

def test_dropout_rate_and_the_previous_sample_again():
    fs = FaultySensor(SensorFaults(dropout=0.3), seed=0)
    out = stream(fs)
    rate = fs.counts["dropout"] / (N - 1)          # the first tick has nothing to repeat
    assert within_3_sigma(fs.counts["dropout"], N - 1, 0.3), rate
    assert out[0].t == 0.0
    for k in range(1, N):                          # a lost sample: the previous one again
        assert out[k] is out[k - 1] or out[k].t == pytest.approx(k * TICK)
    repeats = sum(out[k] is out[k - 1] for k in range(1, N))
    assert repeats == fs.counts["dropout"]
    assert {k for k, v in fs.counts.items() if v} == {"dropout"}


def test_misread_rate_draws_another_known_marking():
    fs = FaultySensor(SensorFaults(misread=0.05), seed=0, markings=MARKINGS)
    true = frozenset({"a-1"})
    out = [fs.filter_marking(true) for _ in range(N)]
    wrong = [m for m in out if m != true]
    assert len(wrong) == fs.counts["misread"]      # always another marking, never the same
    assert within_3_sigma(fs.counts["misread"], N, 0.05), fs.counts["misread"] / N
    others = set(MARKINGS) - {true}
    assert set(wrong) == others                    # uniform over the other known markings
    for m in others:
        assert within_3_sigma(wrong.count(m), len(wrong), 1 / 3)


def test_q_noise_std_in_x_y_and_angle_over_lever():
    lever = 20.0
    fs = FaultySensor(SensorFaults(q_noise=0.5), seed=0, lever=lever)
    d = np.array([np.subtract(f.q, sample(k).q) for k, f in enumerate(stream(fs))])
    tol = 3.0 / math.sqrt(2 * N)                   # relative std error of a std estimate
    assert d[:, 0].std() == pytest.approx(0.5, rel=tol)
    assert d[:, 1].std() == pytest.approx(0.5, rel=tol)
    assert d[:, 2].std() == pytest.approx(0.5 / lever, rel=tol)
    assert abs(d[:, 0].mean()) < 3 * 0.5 / math.sqrt(N)
    assert fs.counts["q_noise"] == N


@pytest.mark.parametrize("delay, age", [(0.005, 0.005), (0.0025, 0.003)])
def test_delay_returns_the_sample_from_delay_ago(delay, age):
    """The newest sample at least `delay` old; before that much has passed, the first."""
    fs = FaultySensor(SensorFaults(delay=delay), seed=0)
    out = stream(fs, 200)
    lag = round(age / TICK)
    for k, s in enumerate(out):
        assert s.t == pytest.approx(max(0.0, (k - lag) * TICK), abs=1e-12)
        assert s.q == sample(max(0, k - lag)).q
    assert fs.counts["delay"] == 199                # every tick but the first got an old one
    assert len(fs._fifo) <= lag + 1                 # only the samples still needed are kept


def test_seeded_reproducibility_and_independent_streams():
    f = SensorFaults(dropout=0.3, delay=0.002, misread=0.2, q_noise=0.1)

    def run(faults, seed):
        fs = FaultySensor(faults, seed=seed, markings=MARKINGS)
        out = [(s.t, s.q, fs.filter_marking(MARKINGS[1])) for s in stream(fs, 2000)]
        return out, dict(fs.counts)

    assert run(f, 7) == run(f, 7)
    assert run(f, 7) != run(f, 8)
    fs = FaultySensor(f, seed=7, markings=MARKINGS)    # reset() restarts the streams
    a = [fs.filter_sample(sample(k)).q for k in range(100)]
    fs.reset()
    assert a == [fs.filter_sample(sample(k)).q for k in range(100)]

    # switching misread on or off does not move the dropouts
    def drops(faults):
        fs = FaultySensor(faults, seed=3, markings=MARKINGS)
        out = []
        for k in range(2000):
            s = fs.filter_sample(sample(k))
            fs.filter_marking(MARKINGS[0])
            out.append(s.t)
        return out

    assert drops(SensorFaults(dropout=0.3)) == drops(SensorFaults(dropout=0.3, misread=0.5))


@pytest.mark.parametrize("kwargs, field", [
    ({"dropout": 1.5}, "dropout"), ({"dropout": -0.1}, "dropout"),
    ({"misread": 2.0}, "misread"), ({"misread": float("nan")}, "misread"),
    ({"delay": -0.001}, "delay"), ({"delay": float("inf")}, "delay"),
    ({"q_noise": -0.5}, "q_noise"), ({"q_noise": float("nan")}, "q_noise"),
    ({"dropout": "0.3"}, "dropout"),
])
def test_invalid_parameters_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field} must be"):
        SensorFaults(**kwargs)


def test_misread_needs_markings_and_no_faults_is_inactive():
    with pytest.raises(ValueError, match="misread needs"):
        FaultySensor(SensorFaults(misread=0.1), seed=0, markings=[frozenset()])
    assert not SensorFaults().active
    assert SensorFaults(delay=0.001).active
    fs = FaultySensor(SensorFaults(), seed=0)
    s = sample(3)
    assert fs.filter_sample(s) is s and fs.filter_marking(MARKINGS[2]) == MARKINGS[2]
    assert fs.events() == {}


# --- runs on the dual peg -----------------------------------------------------------------

HARSH = {
    "dropout": SensorFaults(dropout=0.3),
    "delay": SensorFaults(delay=0.005),
    "misread": SensorFaults(misread=0.05),
    "q_noise": SensorFaults(q_noise=0.5),
    "all": SensorFaults(dropout=0.3, delay=0.005, misread=0.05, q_noise=0.5),
}


@pytest.fixture(scope="module")
def tables(dual_table_32):
    return TableSet.load(dual_table_32)


def _run(tables, faults, speed, seed=0, **kw):
    return run_insertion(tables, RunConfig(speed=speed, angle=np.radians(30.0), seed=seed,
                                           latency=LatencyConfig(fixed=TABLE_LATENCY), faults=faults, **kw))


@pytest.mark.parametrize("speed", [370.0, 1500.0], ids=["37cm/s", "150cm/s"])
@pytest.mark.parametrize("name", list(HARSH))
def test_harsh_faults_end_with_a_judge_cause(tables, name, speed):
    f = HARSH[name]
    r = _run(tables, f, speed, record=False)
    assert r.cause in CAUSES, (r.cause, r.detail)
    assert r.success == (r.cause == "success")
    assert 0.0 < r.time_s <= 1.0 + 600.0 / speed + 0.01
    active = {k for k in ("dropout", "delay", "misread", "q_noise") if getattr(f, k) > 0}
    faults = {k[len("fault_"):]: v for k, v in r.events.items() if k.startswith("fault_")}
    assert set(faults) == active
    assert all(v > 0 for v in faults.values()), faults
    if "dropout" in active:
        assert within_3_sigma(faults["dropout"], len(r.latency_s) - 1, 0.3)


def test_same_seed_same_run(tables):
    f = HARSH["all"]
    a, b = _run(tables, f, 1500.0), _run(tables, f, 1500.0)
    assert a.trace == b.trace and a.true_trace == b.true_trace
    assert a.samples["q"] == b.samples["q"] and a.events == b.events
    assert (a.cause, a.time_s, a.peak_force_n) == (b.cause, b.time_s, b.peak_force_n)
    c = _run(tables, f, 1500.0, seed=1)
    assert c.events != a.events or c.trace != a.trace


def test_the_judge_sees_the_true_state(tables, monkeypatch):
    """With noise, delay and misreads, the Judge still gets the plant's pose and the
    geometric truth, and the recorded samples are the true ones."""
    import runtime.run as run_mod
    from runtime.world import World
    tf = tables.file
    world = World(tf.task(), seed=0)
    seen = []

    class Recording(Judge):
        def update(self, s, marking):
            seen.append(s.q == world.q and marking == world.truth()
                        and s.contacts == world.sense().contacts)
            return super().update(s, marking)

    monkeypatch.setattr(run_mod, "Judge", Recording)
    f = SensorFaults(delay=0.005, misread=0.2, q_noise=0.5)
    r = run_insertion(tables, RunConfig(speed=370.0, angle=np.radians(30.0), seed=0,
                                        latency=LatencyConfig(fixed=TABLE_LATENCY), faults=f), world=world)
    assert seen and all(seen)
    assert r.samples["marking"] != r.samples["truth"]         # the controller was misled
    assert r.events["fault_misread"] > 0


# --- the CLI ------------------------------------------------------------------------------

def test_cli_misread_reports_the_fault_counters(dual_table_8, capsys):
    rc = main(["run", dual_table_8, "--speed", "37cm/s", "--angle", "30deg", "--latency",
               "0", "--t-max", "0.2", "--misread", "0.05", "--json"])
    r = json.loads(capsys.readouterr().out)
    assert rc == (0 if r["success"] else 1)          # a short budget: usually a timeout
    assert r["cause"] in CAUSES
    f = r["faults"]
    assert f["misread"] == 0.05 and f["dropout"] == 0.0 and f["delay_s"] == 0.0
    assert f["q_noise_mm"] == 0.0
    assert set(f["counts"]) == {"dropout", "delay", "misread", "q_noise"}
    assert 0 < f["counts"]["misread"] < r["decisions"]
    assert f["counts"]["misread"] == r["events"]["fault_misread"]
    assert f["counts"]["dropout"] == f["counts"]["delay"] == f["counts"]["q_noise"] == 0


def test_cli_fault_units(dual_table_8, capsys):
    def faults(*extra):
        rc = main(["run", dual_table_8, "--speed", "37cm/s", "--angle", "30deg",
                   "--latency", "0", "--t-max", "0.01", *extra, "--json"])
        assert rc == 1                               # 10 ms: a timeout, exit status 1
        return json.loads(capsys.readouterr().out)["faults"]

    a = faults("--sensor-delay", "5ms", "--q-noise", "0.05")     # cm: the task's unit
    b = faults("--sensor-delay", "0.005", "--q-noise", "0.5mm")
    assert a == b
    assert a["delay_s"] == pytest.approx(0.005) and a["q_noise_mm"] == pytest.approx(0.5)


@pytest.mark.parametrize("extra, message", [
    (("--dropout", "1.5"), r"--dropout 1\.5: must be between 0 and 1"),
    (("--dropout", "often"), "--dropout often: give a probability"),
    (("--misread=-0.1",), "--misread -0.1: must be between 0 and 1"),
    (("--sensor-delay", "5min"), "--sensor-delay 5min: give a time in s"),
    (("--sensor-delay=-1ms",), "--sensor-delay -1ms: must be >= 0"),
    (("--q-noise=-1",), "--q-noise -1: must be >= 0"),
    (("--q-noise", "1kg"), r"--q-noise 1kg: neither a number \(in cm\)"),
])
def test_cli_fault_errors(dual_table_8, capsys, extra, message):
    assert main(["run", dual_table_8, "--speed", "37cm/s", *extra]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert cap.out == "" and len(lines) == 1 and lines[0].startswith("deca run: error:")
    assert re.search(message, lines[0]), lines[0]

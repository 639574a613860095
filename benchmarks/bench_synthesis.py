"""Max-min velocity synthesis: exact batch solver vs cvxpy + Clarabel (DPP re-solve).

    python benchmarks/bench_synthesis.py [--json] [--repeats 5] [--seed 0]

Instances: every (marking, next transition) of tasks/dual_peg.yaml, at the marking's state
samples and at random neighbours of them (±2 mm, ±2 deg), rows built by
compiler.synthesis.controls.row_vectors. The same instances go to both solvers in one run:
  * exact: maxmin_exact over each batch of equal row count m (one core: BLAS threads are
    pinned to 1 before numpy loads; the solver itself is elementwise numpy);
  * clarabel: ClarabelMaxMin(m).solve per instance (DPP parameters, canonicalised once),
    on a random subsample of the same instances.
Reported: medians over repeats; throughput ratio exact/clarabel; single-instance latency
of each; the feasible fraction for m <= 8; the rate on the infeasible instances (the
"infeasible-heavy" mix), with and without the automatic relaxation; the table path's
throughput (synthesize_batch over every (marking, transition) at its state samples).

Online section (one decision at a time, the online controllers' case), on configurations
near the dual peg's state samples, every figure also as a ratio to cvxpy + Clarabel
measured in the same run (ratio = clarabel time / backend time):
  * per_solve: one max-min solve on the pipeline's own rows (kept contacts projected):
    fast.maxmin_one, DAQP (qp.maxmin_daqp), Clarabel's Python API without cvxpy, OSQP
    (both on the QP min |v|^2/2 s.t. G v >= 1, set up once per m, data updated per solve),
    cvxpy + Clarabel (DPP re-solve); median and p99;
  * solver_steps: the solver part of a decision -- max-min, relaxation, posture step -- on
    precomputed rows, per backend;
  * synthesize: a whole synthesize call (rows, keep, guard, geometry included), per solver
    (exact and daqp run the scalar geometry of compiler/synthesis/scalar.py), and
    "exact_vectorised_geometry": pipeline.run with the exact scalar solvers on the numpy
    contact model (N = 1), the path before scalar.py;
  * geometry: the geometry of one decision alone -- kept-contact rows (keep_rows), the
    projection onto the state's manifold, the approach-speed cap of a command -- vectorised
    (numpy, N = 1) and scalar (scalar.py), with the ratio vectorised / scalar.

The instances are built in synthesis_cases.py and the online section measured in
synthesis_online.py, modules next to this script (imported from the script's directory).
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]      # for tasks/dual_peg.yaml only

from compiler.model.analysis import analyse  # noqa: E402
from compiler.synthesis.controls import discrete_control  # noqa: E402
from compiler.synthesis.maxmin import maxmin_exact  # noqa: E402
from compiler.synthesis.pipeline import synthesize, synthesize_batch, synthesize_from_rows  # noqa: E402
from compiler.synthesis.reference import ClarabelMaxMin  # noqa: E402
from compiler.task.load import load_task  # noqa: E402

# siblings in benchmarks/ (a script's own folder is importable when it runs as a script)
from synthesis_cases import TOL, control_jobs, instances  # noqa: E402
from synthesis_online import online  # noqa: E402


def _median_rate(fn, n, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return n / float(np.median(times)), float(np.median(times))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--clarabel-samples", type=int, default=400)
    ap.add_argument("--online-per-control", type=int, default=4,
                    help="configurations per (marking, transition) for the online section")
    ap.add_argument("--copies", type=int, default=8,
                    help="tile the instance set this many times for the batch timing")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    task = load_task(ROOT / "tasks" / "dual_peg.yaml")
    an = analyse(task)
    groups = instances(an, task, rng)
    Gm = {m: np.concatenate([G for _, G in lst]) for m, lst in groups.items()}
    res = {"task": task.name, "seed": args.seed, "repeats": args.repeats,
           "instances": {int(m): int(len(G)) for m, G in sorted(Gm.items())}}

    # feasibility of the unrelaxed problem, per m
    T = {m: maxmin_exact(G)[0] for m, G in Gm.items()}
    small = [m for m in Gm if m <= 8]
    n_small = sum(len(Gm[m]) for m in small)
    n_feas = sum(int((T[m] > TOL).sum()) for m in small)
    res["feasible_rate_m_le_8"] = n_feas / n_small
    res["feasible_rate_all"] = (sum(int((T[m] > TOL).sum()) for m in Gm)
                                / sum(len(G) for G in Gm.values()))

    # exact batch throughput: feasible instances with m <= 8, grouped by m, tiled
    feas = {m: np.tile(Gm[m][T[m] > TOL], (args.copies, 1, 1)) for m in small}
    nf = sum(len(G) for G in feas.values())
    rate_f, _ = _median_rate(lambda: [maxmin_exact(G) for G in feas.values()], nf, args.repeats)
    allm = {m: np.tile(G, (args.copies, 1, 1)) for m, G in Gm.items()}
    na = sum(len(G) for G in allm.values())
    rate_all, _ = _median_rate(lambda: [maxmin_exact(G) for G in allm.values()], na,
                               args.repeats)
    per_m = {}
    for m, G in sorted(feas.items()):
        if len(G) >= 1000:
            per_m[int(m)] = _median_rate(lambda G=G: maxmin_exact(G), len(G), args.repeats)[0]
    # infeasible-heavy: only the instances whose full problem is infeasible
    inf = {m: Gm[m][T[m] <= TOL] for m in Gm}
    inf = {m: G for m, G in inf.items() if len(G)}
    ctl = {m: groups[m][0][0] for m in inf}           # row labels only matter for ties
    ni = sum(len(G) for G in inf.values())
    if ni:
        rate_inf_raw, _ = _median_rate(lambda: [maxmin_exact(G) for G in inf.values()], ni,
                                       args.repeats)
        rate_inf_relax, _ = _median_rate(
            lambda: [synthesize_from_rows(ctl[m], G, task.lever) for m, G in inf.items()],
            ni, max(1, args.repeats // 2))
    else:
        rate_inf_raw = rate_inf_relax = None
    res["exact"] = {"feasible_m_le_8_per_s": rate_f, "all_per_s": rate_all,
                    "feasible_per_m_per_s": per_m, "infeasible_only_per_s": rate_inf_raw,
                    "infeasible_with_relaxation_per_s": rate_inf_relax,
                    "infeasible_instances": ni}

    # Clarabel on a subsample of the same instances (feasible m <= 8 and all)
    solvers = {m: ClarabelMaxMin(m) for m in Gm}
    for m, s in solvers.items():
        s.solve(Gm[m][0])                                 # canonicalise once
    def sample(pool):
        keys = [(m, i) for m, G in pool.items() for i in range(len(G))]
        pick = rng.choice(len(keys), min(args.clarabel_samples, len(keys)), replace=False)
        return [keys[k] for k in pick]
    feas1 = {m: Gm[m][T[m] > TOL] for m in small}
    clar = {}
    for name, pool in (("feasible_m_le_8", feas1), ("all", Gm)):
        picks = sample(pool)
        per = []
        for m, i in picks:
            per.append(solvers[m].solve(pool[m][i])[2])
        wall = []
        for _ in range(max(1, args.repeats // 2)):
            t0 = time.perf_counter()
            for m, i in picks:
                solvers[m].solve(pool[m][i])
            wall.append(time.perf_counter() - t0)
        clar[name] = {"per_s": len(picks) / float(np.median(wall)),
                      "median_solve_s": float(np.median(per)), "samples": len(picks)}
        # exact on exactly the same subsample, batched by m
        sub = {}
        for m, i in picks:
            sub.setdefault(m, []).append(pool[m][i])
        sub = {m: np.tile(np.array(v), (max(1, 20000 // len(v)), 1, 1)) for m, v in sub.items()}
        ns = sum(len(v) for v in sub.values())
        clar[name]["exact_same_points_per_s"] = _median_rate(
            lambda: [maxmin_exact(G) for G in sub.values()], ns, args.repeats)[0]
    res["clarabel"] = clar
    res["ratio_feasible_m_le_8"] = rate_f / clar["feasible_m_le_8"]["per_s"]
    res["ratio_same_points_feasible_m_le_8"] = (clar["feasible_m_le_8"]["exact_same_points_per_s"]
                                               / clar["feasible_m_le_8"]["per_s"])
    res["ratio_all"] = rate_all / clar["all"]["per_s"]
    res["ratio_feasible_m_le_8_vs_median_solve"] = rate_f * clar["feasible_m_le_8"]["median_solve_s"]

    # the dual-peg net has no m in 6..8: a synthetic feasible m = 8 batch for reference
    g8 = rng.normal(size=(65536, 8, 3)) + [2.0, 0.0, 0.0]
    g8 /= np.linalg.norm(g8, axis=2, keepdims=True)
    g8 = g8[maxmin_exact(g8)[0] > TOL]
    res["exact"]["synthetic_feasible_m8_per_s"] = _median_rate(lambda: maxmin_exact(g8),
                                                               len(g8), args.repeats)[0]

    # single-instance latency
    m0 = min(small, key=lambda m: abs(m - 4))
    g1 = Gm[m0][T[m0] > TOL][:1]
    lat = []
    for _ in range(2000):
        t0 = time.perf_counter()
        maxmin_exact(g1)
        lat.append(time.perf_counter() - t0)
    lat_c = [solvers[m0].solve(g1[0])[2] for _ in range(300)]
    marking = next(mk for mk in an.net.markings
                   if len(an.net.place_enabled(mk)) == m0 and mk in an.space.samples)
    c = discrete_control(an.net, marking, an.net.place_enabled(marking)[0])
    q = an.space.samples[marking][0]
    lat_s = []
    for _ in range(500):
        t0 = time.perf_counter()
        synthesize(an.model, c, q, task.lever)
        lat_s.append(time.perf_counter() - t0)
    res["latency_s"] = {"m": int(m0), "exact_maxmin": float(np.median(lat)),
                        "clarabel_dpp_resolve": float(np.median(lat_c)),
                        "synthesize_exact_with_rows": float(np.median(lat_s))}
    res["table_path"] = table_path(an, task, args)
    res["online"] = online(an, task, rng, args)
    res["targets"] = {"ratio_ge_500": res["ratio_feasible_m_le_8"] >= 500,
                      "feasible_m_le_8_ge_300k_per_s": rate_f >= 3e5}
    if args.json:
        json.dump(res, sys.stdout, indent=2)
        print()
    else:
        _print(res)
    return 0


def table_path(an, task, args):
    """synthesize_batch over every (marking, transition) at its state samples."""
    rec = frozenset(an.graph.nodes)
    jobs = control_jobs(an)
    n = sum(len(Q) for _, Q in jobs)
    rate, sec = _median_rate(lambda: [synthesize_batch(an.model, c, Q, task.lever, recoverable=rec)
                                      for c, Q in jobs], n, args.repeats)
    return {"configurations": n, "per_s": rate, "seconds": sec}


def _print(r):
    e, c = r["exact"], r["clarabel"]
    print(f"task {r['task']}, seed {r['seed']}, medians of {r['repeats']} repeats, one core")
    print("instances by row count m: " + ", ".join(f"m={m}: {n}" for m, n in r["instances"].items()))
    print(f"feasible (t > 1e-9) before relaxation: {r['feasible_rate_m_le_8']:.1%} of m <= 8, "
          f"{r['feasible_rate_all']:.1%} of all")
    print(f"exact batch, feasible m <= 8:  {e['feasible_m_le_8_per_s']:>12,.0f} solves/s")
    print("   per m: " + ", ".join(f"m={m}: {v:,.0f}/s" for m, v in e["feasible_per_m_per_s"].items()))
    print(f"exact batch, synthetic feasible m = 8: {e['synthetic_feasible_m8_per_s']:,.0f} solves/s")
    print(f"exact batch, all instances:    {e['all_per_s']:>12,.0f} solves/s")
    if e["infeasible_instances"]:
        print(f"exact, infeasible only ({e['infeasible_instances']}): "
              f"{e['infeasible_only_per_s']:,.0f}/s unrelaxed, "
              f"{e['infeasible_with_relaxation_per_s']:,.0f}/s with relaxation")
    for name in ("feasible_m_le_8", "all"):
        print(f"clarabel DPP re-solve, {name}: {c[name]['per_s']:,.1f} solves/s "
              f"(median solve {c[name]['median_solve_s'] * 1e3:.3f} ms, {c[name]['samples']} "
              f"instances); exact on the same points {c[name]['exact_same_points_per_s']:,.0f}/s")
    print(f"ratio exact/clarabel, feasible m <= 8: {r['ratio_feasible_m_le_8']:,.0f}x "
          f"(same points: {r['ratio_same_points_feasible_m_le_8']:,.0f}x; against Clarabel's median "
          f"solve time: {r['ratio_feasible_m_le_8_vs_median_solve']:,.0f}x); all: {r['ratio_all']:,.0f}x")
    L = r["latency_s"]
    print(f"single instance (m={L['m']}): exact {L['exact_maxmin'] * 1e6:.1f} us, clarabel "
          f"{L['clarabel_dpp_resolve'] * 1e6:.1f} us, synthesize (rows + solve) "
          f"{L['synthesize_exact_with_rows'] * 1e6:.1f} us")
    tp = r["table_path"]
    print(f"table path (synthesize_batch, {tp['configurations']} configurations): "
          f"{tp['per_s']:,.0f}/s")
    o = r["online"]
    print(f"online, {o['decisions']} decisions (rows {o['rows']}); median / p99 us, "
          f"x faster than cvxpy + Clarabel:")
    for sec in ("per_solve", "solver_steps", "synthesize"):
        print(f"  {sec}: " + "; ".join(
            f"{k} {v['median_us']:.1f} / {v['p99_us']:.1f} ({v['ratio_vs_cvxpy_clarabel']:.1f}x)"
            for k, v in o[sec].items()))
    g = o["geometry"]
    print(f"  geometry (rows + keep, projection, speed cap): vectorised "
          f"{g['vectorised']['median_us']:.1f} / {g['vectorised']['p99_us']:.1f}, scalar "
          f"{g['scalar']['median_us']:.1f} / {g['scalar']['p99_us']:.1f} "
          f"({g['ratio_vectorised_vs_scalar']:.1f}x)")
    print(f"targets: >= 500x {'met' if r['targets']['ratio_ge_500'] else 'NOT met'}; "
          f">= 300k/s {'met' if r['targets']['feasible_m_le_8_ge_300k_per_s'] else 'NOT met'}")


if __name__ == "__main__":
    raise SystemExit(main())

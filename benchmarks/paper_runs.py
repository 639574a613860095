"""The paper's §5 experiments, one `deca run` each, side by side with what the paper reports.

    python benchmarks/paper_runs.py [--table tables/dual_peg.h5]

Each row is one seeded insertion of the dual peg by the table controller (measured
decision times, the servo robot: 1 kHz, 2 ms interface, 200 m/s^2). Fig. 15 (a position
error that skips state 1) is a calibration error: the fixture 14.2 mm to the right of where
the robot believes it is, which moves corner a's landing onto corner 2, read by the wrench
monitor (the paper's monitor was wrench-based too) -- once with the localiser told the
error may be that large, once without a localiser (the paper's controller did not
estimate the fixture). Results: docs/results/paper_runs.md and .json; the Fig. 15 force
profiles in docs/img/fig15_localised.png and fig15_uncorrected.png.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from deca_cli import run as deca_run

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results"
IMG = ROOT / "docs" / "img"
FIG15 = ["--speed", "48cm/s", "--angle", "30deg", "--offset", "0,0", "--calibration-error",
         "14.2mm,0,0", "--monitor", "wrench"]
ROWS = [  # (experiment, what the paper reports, deca run arguments)
    ("30°, 37 cm/s (Figs. 11, 13)", "succeeds on the optimal trajectory",
     ["--speed", "37cm/s", "--angle", "30deg"]),
    ("30°, 64 cm/s (Fig. 12)", "succeeds", ["--speed", "64cm/s", "--angle", "30deg"]),
    ("45°, 37 cm/s (Fig. 14)", "unwanted state 4, replans 4-5-3, then 6-7-3, inserts",
     ["--speed", "37cm/s", "--angle", "45deg"]),
    ("45°, 64 cm/s", "as above", ["--speed", "64cm/s", "--angle", "45deg"]),
    ("30°, 150 cm/s", "(beyond the paper's 75 cm/s)", ["--speed", "150cm/s", "--angle", "30deg"]),
    ("20°, 300 cm/s", "(beyond)", ["--speed", "300cm/s", "--angle", "20deg"]),
    ("Fig. 15, localiser (box ±15 mm, ±1°)", "0 → 2 (state 1 skipped), recovers, inserts",
     [*FIG15, "--calibration-box", "15mm,15mm,1deg", "--plot", str(IMG / "fig15_localised.png")]),
    ("Fig. 15, no localiser", "(the paper's controller)",
     [*FIG15, "--calibration-box", "0,0,0", "--plot", str(IMG / "fig15_uncorrected.png")]),
]


def trace_text(r) -> str:
    names = {tuple(m): k for k, m in enumerate(r["trajectory"])}
    states = [names.get(tuple(e["marking"])) for e in r["trace"]]
    return " → ".join("off" if k is None else str(k) for k in states[:8]) + (
        " …" if len(states) > 8 else "")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--table", default=str(ROOT / "tables" / "dual_peg.h5"))
    args = ap.parse_args(argv)
    out, lines = [], ["| experiment | paper | here | first states (plan's numbering) | time | "
                      "peak force | unwanted / recovered | decision median (p99) |",
                      "|---|---|---|---|---|---|---|---|"]
    for name, paper, extra in ROWS:
        r = deca_run(args.table, "--seed", "0", *extra)
        out.append({"experiment": name, "paper": paper, "args": extra, "report": r})
        here = "succeeds" if r["success"] else f"fails ({r['cause']}: {r['detail']})"
        lat = r["latency_us"]
        lines.append(f"| {name} | {paper} | {here} | {trace_text(r)} | "
                     f"{r['time_s'] * 1e3:.0f} ms | {r['peak_force_n']:.1f} N | "
                     f"{r['unwanted']} / {r['recoveries']} | "
                     f"{lat['median']:.0f} µs ({lat['p99']:.0f}) |")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "paper_runs.json").write_text(json.dumps(out, indent=1))
    (OUT / "paper_runs.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

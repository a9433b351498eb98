#!/usr/bin/env python3
"""Compares two results folders of `dnmpc compare` run by run: the largest
relative difference per trace column set (solve times left out) and any
status that differs. Used to check that a change to the solver leaves the
flights unchanged:

    git worktree add ../old REV && (cd ../old && cargo run --release -- compare --out /tmp/old)
    cargo run --release -- compare --out /tmp/new
    python3 docs/compare_traces.py /tmp/old /tmp/new
"""
import csv
import os
import sys

TIMES = ("solve_time_s", "critical_path_s")


def main(a, b):
    worst, runs, other = 0.0, 0, []
    for run in sorted(os.listdir(a)):
        pa, pb = os.path.join(a, run, "trace.csv"), os.path.join(b, run, "trace.csv")
        if not os.path.exists(pa):
            continue
        runs += 1
        if not os.path.exists(pb):
            other.append(f"{run}: missing in {b}")
            continue
        ra, rb = list(csv.DictReader(open(pa))), list(csv.DictReader(open(pb)))
        if len(ra) != len(rb):
            other.append(f"{run}: {len(ra)} against {len(rb)} rows")
            continue
        w = 0.0
        for x, y in zip(ra, rb):
            for k in x:
                if k in TIMES:
                    continue
                if k == "status":
                    if x[k] != y[k]:
                        other.append(f"{run} t={x['t']}: status {x[k]} against {y[k]}")
                    continue
                u, v = float(x[k]), float(y[k])
                w = max(w, abs(u - v) / max(1.0, abs(u)))
        worst = max(worst, w)
        print(f"{run}: largest relative difference {w:.2e}")
    print(f"{runs} runs, largest relative difference {worst:.2e}")
    for line in other:
        print(line)
    return 0 if not other else 1


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: compare_traces.py OLD_RESULTS NEW_RESULTS")
    sys.exit(main(sys.argv[1], sys.argv[2]))

#!/usr/bin/env python3
"""Reads a fulcrum recording back with rerun's own tools, of the version our rerun crate uses.

    check_rrd.py [--streamed] RRD CSV

1. `rerun rrd verify RRD` must accept the file.
2. The EKF's fulcrum-error series, read with rerun's Python API, must equal the error computed
   from the CSV of the same run (columns ekf_x/y/z and true_f_x/y/z), step for step.
3. With a virtual wall (column penetration_true), /wall/penetration/true must equal it too.
With --streamed (a recording received over gRPC by `rerun --save`, stopped with a signal, so
without the footer a finished file has), step 1 is skipped.
Run by .ci/run in a virtual environment with rerun-sdk pinned to Cargo.lock's rerun.
"""

import csv
import math
import shutil
import subprocess
import sys
from pathlib import Path


def rerun_cli() -> str:
    here = Path(sys.executable).parent / "rerun"
    return str(here) if here.exists() else (shutil.which("rerun") or "rerun")


def read_series(rrd: str, entity: str):
    from rerun.experimental import RrdReader

    table = RrdReader(rrd).stream().collect().reader(index="step", contents=entity).to_arrow_table()
    names = table.column_names
    value_col = next(n for n in names if n.startswith(entity) and "scalars" in n.lower())
    steps = table.column("step").to_pylist()
    values = table.column(value_col).to_pylist()
    out = {}
    for s, v in zip(steps, values):
        if v is None:
            continue
        out[int(s)] = v[0] if isinstance(v, list) else v
    return out


def main() -> int:
    args = sys.argv[1:]
    streamed = args[:1] == ["--streamed"]
    rrd, csv_path = args[-2], args[-1]
    if not streamed:
        subprocess.run([rerun_cli(), "rrd", "verify", rrd], check=True)
    series = read_series(rrd, "/errors/fulcrum/ekf")
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    if len(series) != len(rows):
        print(f"{rrd}: {len(series)} recorded steps, {csv_path}: {len(rows)} rows", file=sys.stderr)
        return 1
    # Scene runs number steps from 1 (after the step), kinematic runs from 0 (the sample).
    steps = sorted(series)
    worst = 0.0
    for step, row in zip(steps, rows):
        e = math.dist(
            [float(row[f"ekf_{a}"]) for a in "xyz"], [float(row[f"true_f_{a}"]) for a in "xyz"]
        )
        worst = max(worst, abs(e - series[step]))
    # The CSV holds the shortest round-trip decimal of each f64, the recording the f64 error
    # itself: the only difference is the last bit of the norm, ~1e-16 m.
    if worst > 1e-12:
        print(f"{rrd}: EKF error differs from the CSV by {worst} m", file=sys.stderr)
        return 1
    status = "received" if streamed else "verified"
    print(f"{rrd}: {status}; {len(rows)} steps of /errors/fulcrum/ekf equal the CSV (max diff {worst:.1e} m)")
    if rows and "penetration_true" in rows[0]:
        wall = read_series(rrd, "/wall/penetration/true")
        diff = max(abs(float(row["penetration_true"]) - wall[step]) for step, row in zip(sorted(wall), rows))
        # Shortest round-trip decimals: exact.
        if len(wall) != len(rows) or diff != 0.0:
            print(f"{rrd}: wall penetration: {len(wall)} steps, max diff {diff} m", file=sys.stderr)
            return 1
        print(f"{rrd}: {len(rows)} steps of /wall/penetration/true equal the CSV exactly")
    return 0


if __name__ == "__main__":
    sys.exit(main())

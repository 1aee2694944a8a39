"""``ros2 run hb_bag export_load <bag> <table.csv>``: a recorded load as a table for the plant.

Writes the bag's /bearing/load as CSV ``t_s,W_N,theta_rad`` (one row per stamp, full
float precision), the format of the plant's ``load_profile: recorded`` with
``load_file``: the simulated plant then sees, step by step, the load of the recorded run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from hb_bag.bag import LOAD, BagError, Series, read_series, unique_by_stamp


def write_load_table(load: Series, path: Path) -> int:
    """Write (t, W, theta) rows of ``load`` (unique stamps) to ``path``; return the row count."""
    s = unique_by_stamp(load)
    np.savetxt(path, np.column_stack([s.stamp, s.values[:, 0], s.values[:, 1]]), delimiter=",",
               fmt="%.17g", header="t_s,W_N,theta_rad", comments="")
    return int(s.stamp.size)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag", type=Path)
    parser.add_argument("table", type=Path, help="CSV file to write")
    args = parser.parse_args(argv)
    try:
        series = read_series(args.bag)
        if LOAD not in series:
            raise BagError(f"{args.bag}: no {LOAD} recorded")
        rows = write_load_table(series[LOAD], args.table)
    except BagError as err:
        print(f"export_load: {err}", file=sys.stderr)
        return 1
    print(f"export_load: {rows} rows to {args.table}; use it with "
          f"-p load_profile:=recorded -p load_file:={args.table.resolve()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

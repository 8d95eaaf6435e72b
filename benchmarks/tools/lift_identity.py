"""Re-run committed lifts with the current code and compare their raw logs byte for byte.

    python benchmarks/tools/lift_identity.py [--regime paper] [--lifts 4]

A code change to the cell or the collection that should not change behaviour is checked this way
before its stages' new dependency hashes are recorded with ``dvc commit -f``: lifts spread over
``data/<regime>/collect/lifts.csv`` (the first, the last and evenly between) are run again with
their recorded mass, angle, limits and seed, and every file of each new log is compared with the
committed one under ``data/<regime>/raw/``. Exit status 1 if any differs.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from gompst.cell.collection import CellLift
from gompst.config import load_params


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--regime", default="paper")
    parser.add_argument("--lifts", type=int, default=4)
    args = parser.parse_args(argv)
    cfg = load_params(regime=args.regime)
    lift = CellLift(OmegaConf.to_container(cfg, resolve=True))
    table = pd.read_csv(f"data/{args.regime}/collect/lifts.csv")
    picks = np.unique(np.linspace(0, len(table) - 1, args.lifts).round().astype(int))
    differing = 0
    with tempfile.TemporaryDirectory() as tmp:
        for _, row in table.iloc[picks].iterrows():
            lift(row.mass_kg, row.grasp_angle_deg, row.a_max, row.j_max, int(row.seed), Path(tmp))
            ref, new = Path(f"data/{args.regime}/raw/{row.lift_id}"), Path(tmp) / row.lift_id
            bad = [f.name for f in new.iterdir() if (ref / f.name).read_bytes() != f.read_bytes()]
            differing += bool(bad)
            print(f"{row.lift_id}: {'identical' if not bad else 'DIFFERENT: ' + ', '.join(bad)}")
    return 1 if differing else 0


if __name__ == "__main__":
    raise SystemExit(main())

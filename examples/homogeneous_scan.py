"""Issue 35's homogeneous state: the driven gas's T and a2 in MD against density, disks and
spheres, beside the first-Sonine theory (dilute and Enskog: the Delta model's T_st does not
depend on n in Enskog's theory; does MD's?).

Each density runs 4 seeds x (200 + 2000) collisions per particle (the theory's collision
frequency sets the times) in a square (cubic) periodic box of about N particles.

    python examples/homogeneous_scan.py --dim 2 --out runs/homogeneous2d.json
    python examples/homogeneous_scan.py --dim 3 --densities 0.05,0.1,0.2,0.3 --out runs/homogeneous3d.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from grainflow.experiments.homogeneous import homogeneous_comparison
from grainflow.io import write_json
from grainflow.theory.kinetics import DeltaModel

DENSITIES = {2: (0.005, 0.014, 0.028, 0.056, 0.1, 0.2, 0.3), 3: (0.02, 0.05, 0.1, 0.2, 0.3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dim", type=int, default=2)
    parser.add_argument("--densities", default=None)
    parser.add_argument("--particles", type=int, default=400)
    parser.add_argument("--collisions", type=float, default=2000.0, help="measured collisions per particle")
    parser.add_argument("--out", type=Path, default=Path("homogeneous.json"))
    args = parser.parse_args()
    densities = [float(v) for v in args.densities.split(",")] if args.densities else DENSITIES[args.dim]
    rows = []
    for n in densities:
        side = max(4, round((args.particles / n) ** (1 / args.dim)))
        lengths = (float(side),) * args.dim
        N = round(n * side**args.dim)
        rate = DeltaModel(0.85, 0.1643, N / side**args.dim, dim=args.dim).collision_frequency
        t0 = time.perf_counter()
        row = homogeneous_comparison(n_particles=N, lengths=lengths, seeds=range(4), equilibrate=200 / rate,
                                     duration=args.collisions / rate)
        row.update(n_particles=N, lengths=list(lengths), seconds=time.perf_counter() - t0)
        rows.append(row)
        print(json.dumps({k: row[k] for k in ("density", "packing_fraction", "T_md", "T_md_err", "T_theory",
                                              "a2_md", "a2_md_err", "a2_theory", "seconds")}), flush=True)
        write_json(args.out, {"dim": args.dim, "rows": rows})


if __name__ == "__main__":
    main()

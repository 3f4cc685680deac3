"""Issue 35's measurement: the convection gas's response to one mode of W at a time, at
+w0 and -w0, over k lambda = 0.03 .. 1 in one 2D box (alpha 0.85, Delta 0.1643, n = 0.028).

The box is 2654 x 30 (k lambda = 0.03 M for the mode M, lambda = 12.67 the mean free path);
w0 = 0.2 (the cubic term shifts the odd part by about w0^2/8 = 0.5 % in a barometric gas).
Each mode runs `realisations` per sign; the equilibration is three times the mode's slowest
hydrodynamic time tau = 1/(nu k^2) (nu = eta0/(m n0)), and the duration aims at a few parts in
1e3 of n1_k/W_k: duration = 690 tau (the per-realisation error ~ sqrt(2 n0/V) sqrt(2 tau/D)),
capped by --max-duration (the small-k modes then reach a percent). Resumable: one store per
mode (out/M<m>/plus, minus); each finished mode's record is out/M<m>.json.

    python examples/response_scan.py --out runs/response2d --workers 1
    python examples/response_scan.py --modes 33,25,19 --max-duration 1e5 --out runs/response2d
    python examples/response_scan.py --table --out runs/response2d   # the Markdown table of what is stored
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from grainflow.experiments.response import measure_response
from grainflow.io import write_json
from grainflow.theory.kinetics import DeltaModel

LENGTHS = (2654.0, 30.0)
DENSITY = 0.028
MODES = (33, 25, 19, 14, 10, 7, 5, 3, 2, 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", default=",".join(map(str, MODES)))
    parser.add_argument("--box", default=",".join(f"{v:g}" for v in LENGTHS), help="LX,LY[,LZ] (3D: spheres)")
    parser.add_argument("--density", type=float, default=DENSITY)
    parser.add_argument("--w0", type=float, default=0.2)
    parser.add_argument("--alpha", type=float, default=0.85, help="1 with --delta 0: the elastic control")
    parser.add_argument("--delta", type=float, default=0.1643)
    parser.add_argument("--realisations", type=int, default=4)
    parser.add_argument("--max-duration", type=float, default=1e5)
    parser.add_argument("--seed", type=int, default=35)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--out", type=Path, default=Path("response2d"))
    parser.add_argument("--table", action="store_true", help="print the table of the finished modes and stop")
    args = parser.parse_args()
    if args.table:
        print(table(args.out))
        return
    lengths = tuple(float(v) for v in args.box.split(","))
    n_particles = round(args.density * math.prod(lengths))
    # the driven gas's viscosity sets the durations of both (the elastic gas's is within a few %)
    gas = DeltaModel(0.85, 0.1643, n_particles / math.prod(lengths), dim=len(lengths))
    nu = gas.eta0 / (gas.mass * gas.density)
    for mode in (int(m) for m in args.modes.split(",")):
        k = 2 * math.pi * mode / lengths[0]
        tau = 1.0 / (nu * k * k)
        duration = float(min(args.max_duration, round(690 * tau, -3)))
        t0 = time.perf_counter()
        r = measure_response(lengths, density=args.density, mode=mode, w0=args.w0, alpha=args.alpha, delta=args.delta,
                             realisations=args.realisations,
                             duration=duration, seed=args.seed + mode, workers=args.workers,
                             store=args.out / f"M{mode}")
        d = r.to_dict()
        write_json(args.out / f"M{mode}.json", d)
        ns = d["theory"]["ideal"]
        print(json.dumps({"mode": mode, "k_lambda": round(d["k_mean_free_path"], 4), "duration": duration,
                          "n_response": d["n_response"], "n_response_err": d["n_response_err"],
                          "n_ns": ns["n_response"], "T_response": d["T_response"],
                          "T_response_err": d["T_response_err"], "T_ns": ns["T_response"],
                          "n_even": d["n_even"], "n_even_err": d["n_even_err"], "events": d["events"],
                          "seconds": round(time.perf_counter() - t0)}), flush=True)


def table(folder: Path) -> str:
    """The finished modes of a scan as a Markdown table: MD against the NS theories."""
    rows = sorted((json.loads(p.read_text()) for p in folder.glob("M*.json")), key=lambda d: d["k"])
    out = ["| M | k lambda | n1/W MD | NS ideal | NS Enskog | T1/W MD | NS ideal | NS Enskog | free streaming (a2) | "
           "even part at k | second order at 2k | events |", "|" + " --- |" * 12]
    for d in rows:
        ideal, enskog = d["theory"]["ideal"], d["theory"]["enskog"]
        out.append(f"| {d['mode']} | {d['k_mean_free_path']:.3f} | {d['n_response']:.5f} +- {d['n_response_err']:.5f} | "
                   f"{ideal['n_response']:.5f} | {enskog['n_response']:.5f} | {d['T_response']:.4f} +- "
                   f"{d['T_response_err']:.4f} | {ideal['T_response']:.4f} | {enskog['T_response']:.4f} | "
                   f"{ideal['a2']:.4f} | "
                   f"{d['n_even']:.5f} +- {d['n_even_err']:.5f} | {d['n_second']:.4f} +- {d['n_second_err']:.4f} | "
                   f"{d['events']:.3g} |")
    return "\n".join(out)


if __name__ == "__main__":
    main()

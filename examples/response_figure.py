"""Fig. R from stored records: the response measured one mode at a time (`grainflow response --json`
or `examples/response_scan.py`, one M<mode>.json per mode) against the Navier-Stokes and kinetic
theories (`experiments.response.theory_lines`), with the homogeneous gas's measured distribution
(`grainflow distribution --json`) for the kinetic line "MD's F" and the free-streaming limit of MD's F.
Prints one JSON line per mode: MD and every theory at its k.

    python examples/response_figure.py --scan docs/data/response/response2d \\
        --distribution docs/data/response/distribution2d.json --out figR_2d.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from grainflow.experiments.response import theory_lines
from grainflow.kinetics import DeltaModel
from grainflow.reproduce.plotting import plot_response


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scan", type=Path, required=True, help="a folder of M<mode>.json records")
    parser.add_argument("--distribution", type=Path, default=None, help="grainflow distribution --json output")
    parser.add_argument("--out", type=Path, default=Path("figR.png"))
    args = parser.parse_args()
    records = sorted((json.loads(p.read_text()) for p in args.scan.glob("M*.json")), key=lambda d: d["k"])
    if not records:
        raise SystemExit(f"no M<mode>.json records in {args.scan}")
    distribution = json.loads(args.distribution.read_text()) if args.distribution else None
    first = records[0]
    n0, dim, alpha, delta = first["density"], first["dim"], first["alpha"], first["delta"]
    mean_free_path = first["k_mean_free_path"] / first["k"]
    k = np.array([d["k"] for d in records])
    k_fine = np.geomspace(k.min() / 1.5, k.max() * 1.5, 200)
    cell = float(first.get("cell_size", 1.0))  # the theory as MD realises and measures W: on its cells
    lines = theory_lines(k_fine, density=n0, dim=dim, distribution=distribution, alpha=alpha, delta=delta,
                         cell_size=cell)
    curves = {name: (k_fine * mean_free_path, r.n1, r.T1) for name, r in lines.items()}
    at = theory_lines(k, density=n0, dim=dim, distribution=distribution, alpha=alpha, delta=delta, cell_size=cell)
    for i, d in enumerate(records):
        row = {"mode": d["mode"], "k_lambda": d["k_mean_free_path"], "n_md": d["n_response"],
               "n_md_err": d["n_response_err"], "T_md": d["T_response"], "T_md_err": d["T_response_err"]}
        row |= {f"n_{name}": float(r.n1[i]) for name, r in at.items()}
        row |= {f"T_{name}": float(r.T1[i]) for name, r in at.items()}
        print(json.dumps(row))
    first_sonine = theory_lines(k[:1], density=n0, dim=dim, alpha=alpha, delta=delta)["ideal"]
    free_streaming = {"first Sonine": (first_sonine.n1_free_streaming, first_sonine.T1_free_streaming)}
    if distribution is not None:
        T = distribution["temperature"]
        free_streaming["MD's F"] = (distribution["n1_free_streaming"] * n0 / T, distribution["T1_free_streaming"])
    table = {"k_lambda": [d["k_mean_free_path"] for d in records], "lengths": first["lengths"]}
    for q in ("n", "T"):
        table[f"{q}_response"] = [d[f"{q}_response"] for d in records]
        table[f"{q}_response_err"] = [d[f"{q}_response_err"] for d in records]
    gas = DeltaModel(alpha, delta, n0, dim=dim)
    box = " x ".join(f"{v:g}" for v in first["lengths"])
    title = (f"The gas's response to one mode of W ({box} box, n0 = {n0:.3g}, alpha {alpha}, Delta {delta}, "
             f"lambda = {gas.mean_free_path:.3g}): MD ({first['realisations']} realisations per sign) against the "
             "Navier-Stokes and the kinetic theory")
    print(json.dumps({"figure": str(plot_response(table, curves, free_streaming, args.out, title=title))}))


if __name__ == "__main__":
    main()

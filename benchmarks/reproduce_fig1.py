"""Fig. 1 at the quick preset: wall time, u_kin relative errors, and the compute needed
to match the precision of the paper's protocol (100 realisations x 1e7 measured).

    .venv/bin/python benchmarks/reproduce_fig1.py [--out results]   (reuses stored ensembles)

The paper's estimator is the raw cell-by-cell u_kin: the square of a noisy mean, biased
high by the variance of the mean. Its relative error at the paper's data volume is
estimated from the variance measured here, scaled by (our measured time)/(paper's):
  bias_paper = sqrt(u^2 + var_paper) - u,  var_paper = (raw^2 - u^2) T_here / T_paper,
and its statistical error is sigma_here sqrt(T_here / T_paper) (no better than ours,
which uses exact time integrals); rel_paper = sqrt(bias^2 + stat^2) / u.
grainflow's estimator (bias removed, exact time integrals) has a statistical error
sigma ~ T^(-1/2); the simulated time it needs for rel_paper is T_here (sigma/u / rel_paper)^2.

CPU time: the paper's protocol (1e7 transient + 1e7 measured per realisation) at the
0.27 M events per CPU-second DynamO reaches on this machine kind (the MD issue's figure),
against grainflow's measured events per worker-second with the quick preset's transient.
"""

import argparse
import math
import time

from grainflow.reproduce import PRESETS, reproduce

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="results")
    ap.add_argument("--preset", default="quick")
    args = ap.parse_args()
    t0 = time.perf_counter()
    f1 = reproduce("fig1", preset=args.preset, out=args.out, progress=True)["fig1"]
    wall = time.perf_counter() - t0
    p = PRESETS[args.preset]
    t_here, t_paper = p.realisations * p.duration, 100 * 1e7
    print(f"{args.preset} preset: {f1['events']:.3g} events, {f1['compute_seconds']:.0f} worker-s "
          f"(this call {wall:.0f} s wall)")
    rate = f1["events"] / f1["compute_seconds"]
    print(f"grainflow: {rate / 1e6:.2f} M events per worker-second (DynamO: 0.27 M)")
    print("Lx/Ly  u_kin MD      rel.err  raw      rel.err(paper protocol)  sim. time for it / paper's  CPU / paper's")
    for i, r in enumerate(f1["aspect_ratios"]):
        u, err, raw = f1["u_kin_md"][i], f1["u_kin_md_err"][i], f1["u_kin_md_raw"][i]
        if u <= 2 * err:
            print(f"{r:5g}  {u:.3e} +- {err:.1e}  (not resolved: the noise floor)")
            continue
        var_paper = max(raw**2 - u**2, 0.0) * t_here / t_paper
        bias = math.sqrt(u**2 + var_paper) - u
        stat = err * math.sqrt(t_here / t_paper)
        rel_paper = math.hypot(bias, stat) / u
        need = t_here * (err / u / rel_paper) ** 2
        per_time = 1.62 * f1["n_particles"][i]  # events per time unit of this gas (measured: 162 at N = 100)
        cpu_paper = 100 * (1e7 + 1e7) * per_time / 0.27e6
        cpu_ours = (need + need / p.duration * p.equilibrate) * per_time / rate
        print(f"{r:5g}  {u:.3e}  {err / u:7.3f}  {raw:.2e}  {rel_paper:10.2e}              {need / t_paper:.2f}"
              f"                        1/{cpu_paper / cpu_ours:.0f}")

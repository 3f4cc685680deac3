"""Relaxation time of the paper's gas from the uniform initial state (why a transient
much shorter than the paper's 1e7 suffices).

    .venv/bin/python benchmarks/relaxation.py [--seeds 4] [--aspect 4]

Potential energy (the slowest observable here: the gas must gather in the well) sampled
every 5 time units from t = 0, averaged over seeds; the relaxation time is the 1/e time
of |PE(t) - PE(inf)|, with PE(inf) the mean over the second half of the run.
"""

import argparse

import numpy as np

from grainflow.md import MDConfig, Simulation

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--aspect", type=float, default=4.0)
    ap.add_argument("--duration", type=float, default=2e4)
    args = ap.parse_args()
    lx = 30.0 * args.aspect
    cfg = MDConfig(n_particles=round(25 * args.aspect), lengths=(lx, 30.0), w0=2.0)
    series = []
    for seed in range(args.seeds):
        sim = Simulation(cfg, seed)
        ds = sim.run_sampled(args.duration, interval=5.0)
        series.append(ds["potential_energy"].values)
        t = ds["t"].values
    pe = np.mean(series, axis=0)
    final = pe[len(pe) // 2:].mean()
    dev = np.abs(pe - final)
    tau = float(t[np.argmax(dev < dev[0] / np.e)])
    t99 = float(t[np.argmax(dev < dev[0] / 100)])
    ke_hint = "(kinetic energy relaxes on the cooling time, ~1/zeta ~ 10 time units)"
    print(f"Lx/Ly = {args.aspect:g}: PE(0) = {pe[0]:.2f}, PE(inf) = {final:.2f}; 1/e time {tau:.0f}, "
          f"1 % time {t99:.0f} time units {ke_hint}")

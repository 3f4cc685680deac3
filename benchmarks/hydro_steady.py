"""Steady state of the paper's Lx/Ly = 4 case with the full hydrodynamic equations.

    .venv/bin/python benchmarks/hydro_steady.py [--nx 128 --ny 32 --w0 2] [--method newton|march]

Reports wall time, Newton (or march) steps, Krylov / CG iterations, the final residual
and u_kin (with the perturbative value). The issue's target: 128 x 32 at W0 = 2 in
under 2 minutes on one core.
"""

import argparse
import time

from grainflow.hydro import SolverError, steady_state
from grainflow.theory.kinetics import DeltaModel
from grainflow.theory.periodic import two_mode_potential, two_mode_ukin

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--nx", type=int, default=128)
    ap.add_argument("--ny", type=int, default=32)
    ap.add_argument("--w0", type=float, default=2.0)
    ap.add_argument("--tol", type=float, default=1e-8)
    ap.add_argument("--t-max", type=float, default=3000.0, help="march only")
    ap.add_argument("--method", default="newton", choices=("newton", "march"))
    args = ap.parse_args()
    model = DeltaModel(0.85, 0.1643, 0.028)
    t0 = time.perf_counter()
    try:
        ds = steady_state(two_mode_potential((120, 30), args.w0), (120, 30), model, n0=0.028,
                          shape=(args.nx, args.ny), tol=args.tol, t_max=args.t_max, method=args.method,
                          progress=True)
        status = "converged"
    except SolverError as exc:
        ds, status = exc.result, f"not converged: {exc}"
    wall = time.perf_counter() - t0
    pert = two_mode_ukin(120, 30, model.xi, model.gamma, model.eta0, args.w0)
    print(f"{args.nx} x {args.ny}, W0 = {args.w0}: {status}")
    print(f"wall {wall:.1f} s, {ds.attrs['steps']} steps, {ds.attrs.get('krylov_iterations', 0)} GMRES + "
          f"{ds.attrs['cg_iterations']} CG iterations, "
          f"residual {ds.attrs['final_residual']:.2e}, u_kin {ds.attrs['u_kin']:.4e} (perturbative {pert:.4e}), "
          f"density contrast {ds.attrs['density_contrast']:.2f}")

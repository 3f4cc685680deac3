"""Issue 35: MD's heat flux against the Navier-Stokes heat flux law and the energy balance. For each
mode with a flux record (`grainflow fluxes --json`, one M<mode>.json per mode) and a response record
(`grainflow response --json`: n1, T1 from the exact time integrals), it prints MD's q beside the
theory's (Navier-Stokes, kinetic streaming part), the energy balance k q = -(D/2) n0 G_T T1 with the
theory's G_T, and q = k (kappa0 T1 + mu0 n1) with MD's n1, T1; then the (kappa, mu) that MD's modes
obey (`experiments.fluxes.transport_fit`: its chi^2 says whether any constant pair does) against
the first-Sonine kappa0, mu0. With --distribution, the kinetic response with MD's own distribution
too.

    python examples/response_fluxes.py --fluxes docs/data/response/fluxes2d --scan docs/data/response/response2d \
        --distribution docs/data/response/distribution2d.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from grainflow.experiments.fluxes import flux_theory, transport_fit
from grainflow.experiments.phoresis import GASES
from grainflow.kinetics import DeltaModel


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fluxes", type=Path, required=True)
    parser.add_argument("--scan", type=Path, required=True)
    parser.add_argument("--gas", default="enskog", choices=tuple(GASES))
    parser.add_argument("--distribution", type=Path, default=None)
    args = parser.parse_args()
    distribution = json.loads(args.distribution.read_text()) if args.distribution else None
    rows = []
    for path in sorted(args.fluxes.glob("M*.json"), key=lambda p: int(p.stem[1:])):
        flux = json.loads(path.read_text())
        scan = args.scan / path.name
        if not scan.exists():
            continue
        rows.append((flux, json.loads(scan.read_text())))
    if len(rows) < 2:
        raise SystemExit("need flux and response records of at least two modes")
    n0, dim = rows[0][0]["density"], rows[0][0]["dim"]
    gas = DeltaModel(0.85, 0.1643, n0, dim=dim, **GASES[args.gas])
    s = gas.reference_state()
    print("| M | k lambda | q MD (streaming) | q MD (collisional) | q NS | q kinetic (streaming) | q kinetic, MD's F | "
          "MD / NS (total) | energy balance: MD / (-(D/2) n0 G_T T1/k) | q = k (kappa0 T1 + mu0 n1) with MD's n1, T1 "
          "| P_xx - P_perp MD (kinetic + collisional) | kinetic | kinetic, MD's F | P_xx total / (-n0) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for flux, rec in rows:
        k = flux["k"]
        qc, dqc = flux.get("q_collisional"), flux.get("q_collisional_err")
        if qc is None or qc != qc:  # a record from before the engine summed it: streaming only
            qc, dqc = 0.0, 0.0
        q = flux["q_response"] + qc
        dq = (flux["q_response_err"] ** 2 + dqc**2) ** 0.5
        ac = _measured(flux, "stress_anisotropy_collisional")
        dac = _measured(flux, "stress_anisotropy_collisional_err")
        pc = _measured(flux, "pressure_xx_collisional")
        t = flux["theory"][args.gas]
        balance = -(dim / 2) * s.n0 * s.G_T * rec["T_response"] / k
        law = k * (s.kappa0 * rec["T_response"] + s.mu0 * rec["n_response"])
        md_f = {"q_kinetic_streaming": float("nan"), "stress_anisotropy_kinetic": float("nan")}
        if distribution is not None:
            md_f = flux_theory(k, alpha=0.85, delta=0.1643, density=n0, dim=dim, gases={args.gas: GASES[args.gas]},
                               sonine={p: distribution[f"a{p}"] for p in (3, 4)}, a2=distribution["a2"])[args.gas]
        anis = flux["stress_anisotropy"] + ac
        danis = (flux["stress_anisotropy_err"] ** 2 + dac**2) ** 0.5
        print(f"| {flux['mode']} | {flux['k_mean_free_path']:.2f} | {flux['q_response']:.3e} +- "
              f"{flux['q_response_err']:.1e} | {qc:.2e} +- {dqc:.0e} | {t['q']:.3e} | "
              f"{t['q_kinetic_streaming']:.3e} | {md_f['q_kinetic_streaming']:.3e} | {q / t['q']:.2f} +- "
              f"{dq / t['q']:.2f} | {q / balance:.3f} +- {dq / balance:.3f} | {law:.2e} | "
              f"{anis:.1e} +- {danis:.0e} | {t['stress_anisotropy_kinetic']:.1e} | "
              f"{md_f['stress_anisotropy_kinetic']:.1e} | {(flux['pressure_xx'] + pc) / -n0:.3f} |")
    ks = np.array([f["k"] for f, _ in rows])
    total = [f["q_response"] + _measured(f, "q_collisional") for f, _ in rows]
    total_err = [(f["q_response_err"] ** 2 + _measured(f, "q_collisional_err") ** 2) ** 0.5 for f, _ in rows]
    fit = transport_fit(ks, [r["n_response"] for _, r in rows], [r["T_response"] for _, r in rows], total, total_err,
                        n0=n0, dim=dim)
    print(json.dumps({"fit": fit, "kappa0": s.kappa0, "mu0": s.mu0, "G_T": s.G_T,
                      "kappa_over_kappa0": fit["kappa"] / s.kappa0, "mu_over_mu0": fit["mu"] / s.mu0}))


def _measured(record: dict, key: str) -> float:
    """A collisional part of a flux record, or 0 for a record from before the engine summed it."""
    value = record.get(key)
    return 0.0 if value is None or value != value else float(value)


if __name__ == "__main__":
    main()

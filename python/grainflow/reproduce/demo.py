"""The theory-only job (`grainflow demo`; `make demo` runs the whole reproduction,
`grainflow reproduce all`): the perturbative theory of the paper on periodic boxes,
every number and figure written under one folder.

Parameters are the paper's: Ly = 30 and Lx/Ly in {1.6, 2, 3, 4} (Figs. 1, B),
the two-mode potential Eq. (Wpart). xi, gamma, eta0 are first in the paper's
"arbitrary units" (xi = 3 sigma, gamma = eta0 = W0 = 1); then the kinetic
theory of the Delta model gives u_kin in absolute units (sqrt(T0/m)) for the
simulated gas (alpha = 0.85, Delta = 0.1643, n = 0.028, W0 = 2).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..io import write_json, write_netcdf
from ..theory.kinetics import DeltaModel
from ..theory.periodic import scan_aspect_ratio, solve, two_mode_potential, two_mode_ukin, two_mode_xi_scan
from ..theory.quiescent import assess
from .plotting import plot_aspect_scan, plot_flow, plot_scan

LY = 30.0
ASPECT_RATIOS = (1.6, 2.0, 3.0, 4.0)
XI, GAMMA, ETA0, W0 = 3.0, 1.0, 1.0, 1.0


def _quiescent_examples() -> dict:
    """The paper's examples of Eq. (stat3): which admit a quiescent state."""
    out = {}
    x = np.linspace(-5.0, 5.0, 101)
    X, Y = np.meshgrid(x, x, indexing="ij")
    h = x[1] - x[0]
    for name, W in (("gravity", 2.0 * Y), ("isotropic_harmonic", X**2 + Y**2),
                    ("anisotropic_harmonic", X**2 + 3.0 * Y**2)):
        out[name] = assess(W, h, periodic=False, xi=XI).as_dict()
    for name, (lx, ly) in (("two_mode_rectangle_4to1", (120.0, 30.0)), ("two_mode_square", (30.0, 30.0))):
        shape = (64, 32) if lx != ly else (48, 48)
        xs = [np.arange(n) * L / n for n, L in zip(shape, (lx, ly), strict=False)]
        W = two_mode_potential((lx, ly))(*np.meshgrid(*xs, indexing="ij"))
        out[name] = assess(W, (lx / shape[0], ly / shape[1]), xi=XI).as_dict()
    return out


#: the paper's figure each phoresis scan reproduces
FIGURE_OF = {"janus": "Fig. 2, the Janus intruder |V| vs xi/R", "active": "Fig. E, the active particle |V| vs xi/R"}

PHORESIS_NOTE = ("found: |V| ~ xi^3 (xi -> 0), xi^-2 (xi -> inf). The generic xi^2 term\n"
                 "vanishes for the radial profile e^{-r/R} (Janus) and for a harmonic\n"
                 "delta mu (active): only the surface-layer xi^3 term remains")


def phoresis_scan(name: str, out: Path, stem: str, *, formats=(".png",)) -> dict:
    """|V| versus xi/R for the Janus intruder (Fig. 2) or the active particle (Fig. E):
    data (NetCDF), figure(s), maximum and fitted asymptotic slopes."""
    from ..theory.phoresis import KNOWN_LAWS, speed_scan

    ds = speed_scan(name, np.geomspace(1e-2, 1e2, 41))
    result: dict[str, Any] = {k: v for k, v in ds.attrs.items() if k != "example"}
    write_netcdf(ds, out / f"{stem}.nc")
    result["figures"] = [str(plot_scan(ds["xi"].values, ds["speed"].values, out / f"{stem}{ext}", xlabel=r"$\xi/R$",
                                       ylabel=r"$|V|$", surface=lambda t, p: 1 + np.cos(t),
                                       data_label="harmonic expansion",
                                       title=f"{FIGURE_OF[name]}: maximum at xi/R = {result['xi_at_max']:.3g}",
                                       note=PHORESIS_NOTE, laws=KNOWN_LAWS[name]))
                         for ext in formats]
    return result


def _phoresis_figures(out: Path, say) -> dict:
    """Figs. 2 and E: |V| versus xi/R for the Janus intruder and the active particle."""
    result = {}
    for name, fig in (("janus", "fig2"), ("active", "figE")):
        r = result[name] = phoresis_scan(name, out, f"{fig}_phoresis_{name}")
        say(f"phoresis {name}: max |V| = {r['speed_max']:.4g} at xi/R = {r['xi_at_max']:.3g}; local slopes "
            f"{r['local_slope_at_xi_min']:+.2f} (xi/R = 0.01), {r['local_slope_at_xi_max']:+.2f} (xi/R = 100)")
    return result


def run_demo(out: Path | str = "results", *, progress: bool = True) -> dict:
    out = Path(out)
    t0 = time.perf_counter()
    say = print if progress else (lambda *a, **k: None)
    summary: dict = {"grainflow_version": __version__, "parameters": {"Ly": LY, "xi": XI, "gamma": GAMMA,
                                                                      "eta0": ETA0, "W0": W0}}

    flows = {}
    for r in ASPECT_RATIOS:
        lx = r * LY
        ds = solve(two_mode_potential((lx, LY), W0), (lx, LY), shape=(int(32 * r), 32),
                   xi=XI, gamma=GAMMA, eta0=ETA0)
        tag = f"Lx{lx:g}_Ly{LY:g}"
        write_netcdf(ds, out / f"periodic_two_mode_{tag}.nc")
        plot_flow(ds, out / f"figB_flow_theory_{tag}.png")
        flows[f"{r:g}"] = {"u_kin": ds.attrs["u_kin"],
                           "u_kin_closed_form": two_mode_ukin(lx, LY, XI, GAMMA, ETA0, W0)}
        say(f"flow Lx/Ly = {r:g}: u_kin = {ds.attrs['u_kin']:.6g}")
    summary["flows"] = flows

    scan = two_mode_xi_scan((4.0 * LY, LY), np.geomspace(1e-2, 1e4, 49), gamma=GAMMA, eta0=ETA0, W0=W0)
    write_netcdf(scan, out / "figA_ukin_vs_xi.nc")
    plot_scan(scan["xi"].values, scan["u_kin"].values, out / "figA_ukin_vs_xi.png", xlabel=r"$\xi$",
              closed_form=scan["u_kin_closed_form"].values,
              title="Fig. A (right): u_kin vs xi, two-mode potential, Lx/Ly = 4")
    summary["figA"] = {k: v for k, v in scan.attrs.items() if k not in ("grainflow_version", "lengths", "shape")}
    lo, hi = scan.attrs["slope_small_xi"], scan.attrs["slope_large_xi"]
    say(f"u_kin: local slopes {lo:.4f} (xi = 0.01), {hi:.4f} (xi = 1e4); laws 2, -2; maximum at "
        f"xi = {scan.attrs['xi_at_max']:.4g}")

    aspect = scan_aspect_ratio(np.linspace(1.0, 4.0, 31), ly=LY, xi=XI, gamma=GAMMA, eta0=ETA0, W0=W0)
    write_netcdf(aspect, out / "fig1_theory_ukin_vs_aspect.nc")
    plot_aspect_scan(aspect, out / "fig1_theory_ukin_vs_aspect.png")
    summary["fig1_theory"] = {"aspect_ratios": aspect["aspect_ratio"].values.tolist(),
                              "u_kin_theory": aspect["u_kin"].values.tolist()}

    # Absolute units: the paper's simulated gas (alpha = 0.85, Delta = 0.1643, n = 0.028, W0 = 2).
    model = DeltaModel(alpha=0.85, delta=0.1643, density=0.028)
    state = model.reference_state()
    absolute = {}
    for r in ASPECT_RATIOS:
        lx = r * LY
        ds = solve(two_mode_potential((lx, LY), 2.0), (lx, LY), shape=(int(16 * r), 16), state=state)
        absolute[f"{r:g}"] = ds.attrs["u_kin"] / (state.T0 / state.m) ** 0.5
    summary["kinetics"] = model.as_dict()
    summary["u_kin_over_sqrt_T0_paper_gas"] = absolute
    say(f"Delta model: T_st = {model.steady_temperature:.6f}, a2 = {model.a2:.5f}, xi = {model.xi:.3f}, "
        f"gamma = {model.gamma:.3e}; u_kin/sqrt(T0/m) at Lx/Ly = 4: {absolute['4']:.3e}")

    summary["phoresis"] = _phoresis_figures(out, say)

    summary["quiescent"] = _quiescent_examples()
    for name, v in summary["quiescent"].items():
        say(f"quiescent {name}: {v['case']}")
    summary["wall_seconds"] = time.perf_counter() - t0
    write_json(out / "summary.json", summary)
    say(f"results written under {out}/ in {summary['wall_seconds']:.1f} s")
    return {"out": str(out), "wall_seconds": summary["wall_seconds"],
            "slope_small_xi": lo, "slope_large_xi": hi}

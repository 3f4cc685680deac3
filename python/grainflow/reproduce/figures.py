"""The figures: one method per figure of the paper (and Figs. K, kinetics), each
writing its PNG/PDF and NetCDF and returning its entry of summary.json."""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .. import __version__
from ..errors import GrainflowInputError
from ..io import write_netcdf
from ..theory.kinetics import DeltaModel
from ..theory.periodic import two_mode_flow, two_mode_ukin
from .ensembles import Ensembles, run_ensembles
from .presets import ALPHA, ASPECT_RATIOS, DELTA, LY, PRESETS, W0, nominal_coefficients
from .summary import none_to_nan

#: issue 30's MD gain in u_kin (noise-corrected) of the O(W^2) optimum over the two-mode W at rms
#: 0.5 on 960 x 240 (`examples/optimal_md_check.py`, 16 x 6e4 per W; docs/findings.md): (gain, error)
OPTIMAL_MD_GAIN = (0.32, 0.21)


def _save_both(plot, *args, stem: Path, **kwargs) -> list[str]:
    """A figure as PNG and PDF."""
    return [str(plot(*args, stem.with_suffix(ext), **kwargs)) for ext in (".png", ".pdf")]


def _theory_flow(x, y, lx, ly, model: DeltaModel):
    X, Y = np.meshgrid(x, y, indexing="ij")
    return two_mode_flow(X, Y, lx, ly, model.xi, model.gamma, model.eta0, W0)


class Reproduction:
    def __init__(self, out, preset: str = "quick", *, scheduler: str | None = None, workers: int | None = None,
                 seed: int = 1, progress: bool = True, hydro: bool | None = None):
        if preset not in PRESETS:
            raise GrainflowInputError(f"preset must be one of {', '.join(PRESETS)}, got {preset!r}")
        self.out = Path(out)
        self.preset_name, self.preset = preset, PRESETS[preset]
        hydro = self.preset.hydro if hydro is None else bool(hydro)
        self.seed, self.workers, self.progress, self.hydro = seed, workers, progress, hydro
        self.say = print if progress else (lambda *a, **k: None)
        self.client = None
        self.executor = None
        if scheduler is not None:
            from ..md.ensemble import connect
            self.client = connect(scheduler)
            self.executor = self.client.get_executor()
        self._md: Ensembles | None = None

    def close(self):
        if self.client is not None:
            self.client.close()

    # --- MD ensembles (shared by fig1, figB, figC) -----------------------------------
    def md(self) -> Ensembles:
        if self._md is None:
            self._md = run_ensembles(self.out, self.preset, seed=self.seed, executor=self.executor,
                                     workers=self.workers, progress=self.progress, say=self.say)
        return self._md

    # --- figures -------------------------------------------------------------------------
    def fig1(self) -> dict:
        from ..md.ensemble import BackgroundTask
        # the hydrodynamic column (one core, ~10 s a box) solves beside the MD ensembles
        hydro = BackgroundTask(hydro_column, ASPECT_RATIOS) if self.hydro and self._md is None else None
        try:
            md = self.md()
        except BaseException:
            if hydro is not None:
                hydro.cancel()
            raise
        records, ratios = md.records, md.ratios
        get = lambda key: [rec.estimates[key] for rec in records]  # noqa: E731
        u_md, u_err = get("u_kin"), get("u_kin_err")
        theory = [rec.theory for rec in records]
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = [u / t if t > 0 else None for u, t in zip(u_md, theory, strict=False)]
            ratio_err = [e / t if t > 0 else None for e, t in zip(u_err, theory, strict=False)]
        summary: dict[str, Any] = {
            "aspect_ratios": ratios, "u_kin_md": u_md, "u_kin_md_err": u_err, "u_kin_theory": theory,
            "ratio_md_over_theory": ratio, "ratio_md_over_theory_err": ratio_err,
            "u_kin_md_mode": get("u_kin_mode"), "u_kin_md_mode_err": get("u_kin_mode_err"),
            "u_kin_md_mode_err_realisations": get("u_kin_mode_err_realisations"),
            "u_kin_md_mode_effective_samples": get("mode_amplitude_effective_samples"),
            "u_kin_md_modes_k2": get("u_kin_modes"), "u_kin_md_modes_k2_err": get("u_kin_modes_err"),
            "u_kin_md_raw": get("u_kin_raw"),
            "correlation_md_theory": get("correlation_mode_raw"),
            "reynolds": [rec.numbers["reynolds"] for rec in records],
            "mach": [rec.numbers["mach"] for rec in records],
            "knudsen": [rec.numbers["knudsen"] for rec in records],
            "density_contrast": [rec.numbers["density_contrast"] for rec in records],
            "temperature_md": [rec.temperature for rec in records],
            "n_particles": [rec.config.n_particles for rec in records],
            "u_kin_hydro": None,  # the nonlinear-hydrodynamics column, with hydro=True
            "realisations": self.preset.realisations,
            "equilibrate": self.preset.equilibrate,
            "duration": self.preset.duration, "seed": self.seed, "units": "sigma, sqrt(T_init/m)",
            "events": int(sum(rec.events for rec in records)),
            "compute_seconds": float(sum(rec.compute_seconds for rec in records)),
            "wall_seconds": md.wall_seconds,
        }
        if self.hydro:
            solved = hydro.result() if hydro else {}
            if missing := [r for r in ratios if r not in solved]:  # the preset's own ratios
                solved |= hydro_column(missing)
            values, status = [solved[r][0] for r in ratios], [solved[r][1] for r in ratios]
            for r, st in zip(ratios, status, strict=True):
                self.say(f"hydro Lx/Ly = {r:g}: {st}")
            summary["u_kin_hydro"], summary["hydro_status"] = values, status
        # the theory curve, dense, in the same absolute units
        curve_r = np.linspace(1.0, 4.0, 61)
        curve = [two_mode_ukin(r * LY, LY, *nominal_coefficients(), W0) for r in curve_r]
        r4 = md.at(4.0)
        lx = 4.0 * LY
        x, y = r4.fields["x"].values, r4.fields["y"].values
        tx, ty = _theory_flow(x, y, lx, LY, r4.model)
        square = md.at(1.0).estimates
        floor = square["u_kin"] + square["u_kin_err"]
        note = (f"{self.preset.realisations} realisations x {self.preset.duration:.0e} per point; "
                f"density contrast {summary['density_contrast'][-1]:.1f}, Re {summary['reynolds'][-1]:.1e}, "
                f"Ma {summary['mach'][-1]:.1e}, Kn {summary['knudsen'][-1]:.2f} at Lx/Ly = 4")
        from .plotting import plot_fig1
        figs = _save_both(
            plot_fig1, ratios, u_md, u_err,
            (curve_r, curve),
            (x, y, r4.ux, r4.uy, r4.estimates["u_kin"], "MD simulations, Lx/Ly = 4, N = 100"),
            (x, y, tx, ty, r4.theory, "perturbative theory, Lx/Ly = 4"),
            stem=self.out / "fig1_ukin_vs_aspect", md_mode=get("u_kin_mode"), md_mode_err=get("u_kin_mode_err"),
            noise_floor=floor, note=note, hydro=summary["u_kin_hydro"])
        write_netcdf(xr.Dataset(
            {k: ("aspect_ratio", np.asarray(v, dtype=float)) for k, v in summary.items()
             if isinstance(v, list) and k != "aspect_ratios" and all(isinstance(e, int | float) for e in v)},
            coords={"aspect_ratio": ("aspect_ratio", np.asarray(ratios))},
            attrs={"grainflow_version": __version__, "preset": self.preset_name}), self.out / "fig1_ukin_vs_aspect.nc")
        summary["figures"] = figs
        return summary

    def figB(self) -> dict:
        from .plotting import plot_flow_pairs
        md = self.md()
        pairs: list = []
        out: dict[str, Any] = {}
        for r in (1.6, 2.0, 3.0, 4.0):
            row = md.at(r)
            lx = r * LY
            x, y = row.fields["x"].values, row.fields["y"].values
            tx, ty = _theory_flow(x, y, lx, LY, row.model)
            est = row.estimates
            pairs.append(((x, y, row.ux, row.uy, est["u_kin"],
                           f"MD, Lx/Ly = {r:g}, N = {row.config.n_particles}: u_kin = {est['u_kin']:.2e}"),
                          (x, y, tx, ty, row.theory, f"theory Eq. (upart), Lx/Ly = {r:g}: u_kin = {row.theory:.2e}")))
            out[f"{r:g}"] = {"correlation": est["correlation_mode_raw"],
                             "correlation_noise_corrected": est["correlation_mode"],
                             "mode_amplitude_ratio": (est["u_kin_mode"] / row.theory) if row.theory else None}
        out["figures"] = _save_both(plot_flow_pairs, pairs, stem=self.out / "figB_flows_md_vs_theory",
                                    suptitle="Fig. B: MD (left, reflection-symmetrised ensemble mean) and the "
                                             "perturbative theory Eq. (upart) (right)")
        return out

    def figC(self) -> dict:
        from .plotting import plot_flow_and_density
        row = self.md().at(1.0)
        fields = row.fields
        x, y = fields["x"].values, fields["y"].values
        est = row.estimates
        # Is the square-box flow noise or a flow with the square's full symmetry (which
        # the theory allows beyond O(W^2))? Correlate the mean flow with its image under
        # the diagonal reflection x <-> y: noise gives ~0, a D4-symmetric flow +1.
        jx, jy = fields["jx"].values, fields["jy"].values
        num = float(np.sum(jx * jy.T + jy * jx.T))
        power = float(np.sum(jx**2 + jy**2))
        noise = float(np.sum(fields["jx_err"].values ** 2 + fields["jy_err"].values ** 2))
        diag = num / power if power > 0 else float("nan")
        # the mirror image of the noise is uncorrelated noise: remove its power from the norm
        diag_corrected = num / (power - noise) if power > noise else float("nan")
        flow = (x, y, row.ux, row.uy, est["u_kin"],
                f"MD flow: u_kin = {est['u_kin']:.2e} +- {est['u_kin_err']:.1e}, along the "
                f"rectangular mode {est['u_kin_mode']:.1e} +- {est['u_kin_mode_err']:.1e}")
        dens = (x, y, fields["n"].values, f"MD density (contrast {row.numbers['density_contrast']:.1f})")
        figs = _save_both(plot_flow_and_density, flow, dens, stem=self.out / "figC_flow_square_box",
                          suptitle=f"Fig. C: the square box Lx = Ly = 30, N = 25: no O(W^2) flow; correlation of the flow "
                                   f"with its diagonal mirror image {diag:+.2f} ("
                                   + (f"{diag_corrected:+.2f}" if math.isfinite(diag_corrected) else "undefined")
                                   + " without the noise power)")
        return {"u_kin_md": est["u_kin"], "u_kin_md_err": est["u_kin_err"],
                "u_kin_md_mode": est["u_kin_mode"], "u_kin_md_mode_err": est["u_kin_mode_err"],
                "u_kin_md_mode_effective_samples": est.get("mode_amplitude_effective_samples"),
                "diagonal_mirror_correlation": diag, "diagonal_mirror_correlation_noise_corrected": diag_corrected,
                "figures": figs}

    def figA(self) -> dict:
        from ..theory.periodic import two_mode_xi_scan
        from .plotting import plot_scan
        scan = two_mode_xi_scan((4.0 * LY, LY), np.geomspace(1e-2, 1e4, 49))
        write_netcdf(scan, self.out / "figA_ukin_vs_xi.nc")
        figs = _save_both(plot_scan, scan["xi"].values, scan["u_kin"].values, stem=self.out / "figA_ukin_vs_xi",
                          xlabel=r"$\xi$", closed_form=scan["u_kin_closed_form"].values,
                          title="Fig. A (right): u_kin vs xi, two-mode potential, Lx/Ly = 4 (gamma = eta0 = W0 = 1)")
        return {**{k: v for k, v in scan.attrs.items() if k not in ("grainflow_version", "lengths", "shape")},
                "figures": figs}

    def figO(self) -> dict:
        """No counterpart in the paper: the optimal band-limited W (theory.optimal), its gain
        over the two-mode W of the same l2 norm versus Lx/Ly (xi = 3 and the paper's gas) and
        versus xi, and the optimal patterns at Lx/Ly = 1, 2, 4."""
        from ..theory.optimal import convection_gains, optimal_convection
        from .plotting import plot_optimal_gains, plot_optimal_patterns

        modes = {"paper": 3, "smoke": 1}.get(self.preset_name, 2)
        smoke = self.preset_name == "smoke"
        ratios = (1.0, 2.0) if smoke else (1.0, 1.6, 2.0, 3.0, 4.0)
        xis = (1.0, 10.0) if smoke else (0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0)
        gas = DeltaModel(ALPHA, DELTA, 0.028).reference_state()
        generic = convection_gains(ly=LY, modes=modes, aspect_ratios=ratios, xis=xis)
        paper = convection_gains(ly=LY, modes=modes, state=gas, aspect_ratios=ratios, xis=())
        write_netcdf(generic, self.out / "figO_gains.nc")
        write_netcdf(paper, self.out / "figO_gains_paper_gas.nc")
        figs = _save_both(plot_optimal_gains, generic, paper_gas=paper, stem=self.out / "figO_gains",
                          title=f"Fig. O (no counterpart in the paper): the optimal W (rms W = 1, Fourier modes <= "
                                f"{modes}) against the two-mode W of the same rms, O(W^2) theory")
        patterns = [optimal_convection((r * LY, LY), modes=modes, xi=3.0, gamma=1.0, eta0=1.0)
                    for r in ((1.0, 2.0) if smoke else (1.0, 2.0, 4.0))]
        figs += _save_both(plot_optimal_patterns, patterns, stem=self.out / "figO_patterns",
                           suptitle=f"Fig. O: the optimal W (left) and the two-mode W of the same rms (right) with "
                                    f"their O(W^2) flows, xi = 3, Ly = {LY:g}, modes <= {modes}")
        # the gains against rms on the nonlinear hydrodynamics: the shipped record of
        # examples/optimal_hydro.py (an hour of solves; issue 37), with issue 30's MD point
        from importlib import resources

        from .plotting import plot_optimal_rms_gains
        shipped = resources.files("grainflow") / "data" / "optimal" / "hydro_960x240.json"
        hydro_record = None
        if shipped.is_file():
            import json as _json
            hydro_record = _json.loads(shipped.read_text())
            figs += _save_both(plot_optimal_rms_gains, hydro_record, stem=self.out / "figO_rms_gains",
                               md_points=[(0.5, *OPTIMAL_MD_GAIN, "O(W^2) optimum, MD (issue 30)")])
        from ..theory.optimal import optimal_intruder
        from .plotting import plot_optimal_intruder
        intruder_xis = (0.5, 2.0) if smoke else (0.25, 0.5, 0.85, 2.0, 4.0)
        intruders = [optimal_intruder(xi=x, lmax=1 if smoke else 2) for x in intruder_xis]
        figs += _save_both(plot_optimal_intruder, intruders, stem=self.out / "figO_intruder",
                           title="Fig. O: the W of unit l2 norm (over r > R, l <= 2, every m) with the fastest intruder, "
                                 "against the Janus W of the same norm (no slip, O(W^2) theory)")

        def finite(values):
            return [float(v) if math.isfinite(v) else None for v in values]
        from ..theory.optimal import optimal_active_particle
        actives = [optimal_active_particle(xi=x, lmax=3) for x in intruder_xis]
        return {"active_gain": [r.gain for r in actives], "intruder_xi_over_R": list(intruder_xis),
                "hydro_validity_rms": hydro_record["perturbative_validity_rms"] if hydro_record else None,
                "hydro_gains": hydro_record["gains"] if hydro_record else None,
                "intruder_gain": [r.gain for r in intruders],
                "intruder_speed": [r.speed for r in intruders],
                "intruder_speed_janus": [r.speed_janus for r in intruders],
                "intruder_seconds": [r.seconds for r in intruders],
                "modes": modes, "aspect_ratios": generic["aspect_ratio"].values.tolist(),
                "gain_xi3": finite(generic["gain"].values), "u_kin_optimal_xi3": generic["u_kin_optimal"].values.tolist(),
                "u_kin_two_mode_xi3": generic["u_kin_two_mode"].values.tolist(),
                "gain_paper_gas": finite(paper["gain"].values),
                "u_kin_optimal_paper_gas": paper["u_kin_optimal"].values.tolist(),
                "xis": generic["xi"].values.tolist(), "gain_vs_xi": finite(generic["gain_xi"].values),
                "xi_aspect": generic.attrs["xi_aspect"],
                "seconds_per_optimisation": float(np.median(np.concatenate([generic["seconds"].values,
                                                                             generic["seconds_xi"].values]))),
                "figures": figs}

    def figK(self) -> dict:
        from ..experiments.knudsen import run_scan
        from .plotting import plot_figK
        from .presets import KNUDSEN_PRESETS
        scan = run_scan(KNUDSEN_PRESETS[self.preset_name], self.out / "figK", executor=self.executor, workers=self.workers,
                        progress=self.progress, say=self.say)
        result = scan.to_dict()
        records = result["records"]
        # the flow fields of the largest W0 = 2 box (or the largest box)
        big = max(scan.comparisons, key=lambda c: (c.w0 == max(r["w0"] for r in records), c.lengths[1]))
        extrap = {"ratio_md_hydro": result["extrapolated_ratio_md_hydro"],
                  "ratio_md_perturbative": result["extrapolated_ratio_md_perturbative"]}
        events = sum(r["events"] for r in records)
        title = (f"Fig. K (no counterpart in the paper): the hydrodynamic limit. The paper's gas (alpha 0.85, "
                 f"Delta 0.1643, n 0.028) in Lx/Ly = 4 boxes, MD ({self.preset_name} preset, {events:.2g} events) "
                 "against the O(W0^2) theory and the nonlinear hydrodynamics, one estimator for all three")
        result["figures"] = _save_both(plot_figK, records, extrap, big.fields, stem=self.out / "figK_hydrodynamic_limit",
                                       title=title)
        boxes = [f"W{r['w0']:g}_Ly{r['lengths'][1]:g}" for r in records]
        write_netcdf(xr.Dataset(
            {k: ("box", np.array([none_to_nan(v) for v in vals], dtype=float)) for k, vals in {
                "knudsen": [r["knudsen"] for r in records], "w0": [r["w0"] for r in records],
                "ly": [r["lengths"][1] for r in records], "lx": [r["lengths"][0] for r in records],
                "u_kin_md": [r["md"]["u_kin"] for r in records], "u_kin_md_err": [r["md"]["u_kin_err"] for r in records],
                "u_kin_perturbative": [r["perturbative"]["u_kin"] for r in records],
                "u_kin_hydro": [r["hydro"]["u_kin"] if r["hydro"] else None for r in records],
                "ratio_md_hydro": [r["ratio_md_hydro"] for r in records],
                "ratio_md_hydro_err": [r["ratio_md_hydro_err"] for r in records],
                "ratio_md_perturbative": [r["ratio_md_perturbative"] for r in records],
                "ratio_md_perturbative_err": [r["ratio_md_perturbative_err"] for r in records]}.items()},
            coords={"box": ("box", boxes)},
            attrs={"grainflow_version": __version__, "preset": self.preset_name}), self.out / "figK_hydrodynamic_limit.nc")
        return result

    def _phoresis(self, name: str, fig: str) -> dict:
        from .demo import phoresis_scan
        return phoresis_scan(name, self.out, f"{fig}_phoresis_{name}", formats=(".png", ".pdf"))

    def fig2(self) -> dict:
        return self._phoresis("janus", "fig2")

    def figE(self) -> dict:
        return self._phoresis("active", "figE")

    def fig2md(self) -> list[dict]:
        """Fig. 2 measured: the held Janus intruder in MD (`phoresis_md.measure`) at the
        preset's points, on the theory's curves in absolute units."""
        from ..experiments.phoresis import measure
        from ..potentials import janus
        from ..theory.phoresis import janus_velocity
        from .plotting import plot_fig2md, plot_phoresis_profiles
        from .presets import PHORESIS_PRESETS

        pp = PHORESIS_PRESETS[self.preset_name]
        records, models, profiles = [], [], []
        for k, (density, boundary) in enumerate(pp.points):
            tag = f"n{density:g}_{boundary}"
            m = measure(janus(pp.w0, pp.p, pp.radius), radius=pp.radius, box=pp.box, alpha=ALPHA,
                        delta=DELTA, density=density, boundary=boundary, realisations=pp.realisations,
                        duration=pp.duration, blocks=pp.blocks, seed=self.seed + k, executor=self.executor,
                        workers=self.workers,
                        store=self.out / "fig2md" / tag, progress=self.progress,
                        description=f"janus W0 = {pp.w0:g}, p = {pp.p:g}")
            write_netcdf(m.fields, self.out / "fig2md" / f"fields_{tag}.nc")
            write_netcdf(m.profiles, self.out / "fig2md" / f"profiles_{tag}.nc")
            profiles.append((tag, m.profiles))
            rec = m.to_dict()
            records.append(rec)
            models.append((density, boundary))
            def g(v, spec=".3e"):  # None where an error needs more realisations
                return "n/a" if v is None else format(v, spec)
            self.say(f"fig2md n = {density:g} ({boundary}): xi/R = {rec['xi'] / rec['radius']:.3g}, V_z = "
                     f"{g(rec['velocity'][2])} +- {g(rec['velocity_err'][2], '.1e')}, from the fields "
                     f"{g(rec['velocity_fields'][2])} +- {g(rec['velocity_fields_err'][2], '.1e')} (theory, periodic "
                     f"{rec['gas']} {g(rec['velocity_theory'][2])}, unbounded {g(rec['velocity_theory_unbounded'][2])}),"
                     f" Kn(R) = {rec['knudsen']:.2f}")
        # the theory's curves for the first point's gas (gamma, eta fixed, xi varied as in Fig. 2)
        first = records[0]
        x = np.geomspace(0.1, 10.0, 41)
        curves = {}
        for boundary in sorted({b for _, b in pp.points}):
            v = [janus_velocity(xi * pp.radius, radius=pp.radius, W0=pp.w0, p=pp.p, gamma=first["gamma"],
                                eta=first["eta"], boundary=boundary).V[2] for xi in x]
            curves[boundary] = (x, np.asarray(v))
        title = (f"Fig. 2 measured in MD ({self.preset_name} preset): the Janus intruder W = W0 e^(-r/R)(1 + p cos "
                 f"theta), W0 = {pp.w0:g} T_init, p = {pp.p:g}, R = {pp.radius:g}, held in a {pp.box:g}^3 box of the "
                 f"Delta-model gas; {pp.realisations} x {pp.duration:.0e} per point; V_md = -(mean gas velocity). "
                 f"Curves: the theory for the gas of the first point (n = {pp.points[0][0]:g})")
        figs = _save_both(plot_fig2md, records, curves, stem=self.out / "fig2md_phoresis_janus_md", title=title)
        figs += _save_both(plot_phoresis_profiles, profiles, stem=self.out / "fig2md_profiles",
                           title=f"The fields around the held Janus intruder ({self.preset_name} preset): MD (points, "
                           "errors from the realisations) and the O(W) theory (lines: n1, T1 of the periodic cell, "
                           "Enskog gas); the theory has no O(W) flow")
        for rec in records:
            rec["figures"] = figs
        return records

    def figR(self) -> dict:
        """Fig. R, the gas's own response to W: n1_k/W_k and T1_k/W_k measured in MD one mode at a
        time at +-w0 (`experiments.response.measure_response`, one resumable store per mode under
        out/figR/M<mode>) against k lambda, beside the Navier-Stokes, first-Sonine response of the
        ideal and the Enskog gas (`kinetics.response`) and the free-streaming limit, and the
        hydrostatic balance p1 = -n0 W checked with the Enskog equation of state. The seeds are the
        preset's (seed_base + mode), shifted by 100 (seed - 1): --seed 1 gives the example's ensembles."""
        from ..experiments.response import measure_response, odd_even, theory_lines
        from ..io import json_safe, write_json
        from ..theory.response import response
        from .plotting import plot_response
        from .presets import RESPONSE_PRESETS

        rp = RESPONSE_PRESETS[self.preset_name]
        folder = self.out / "figR"
        measured = []
        for mode in rp.modes:
            m = measure_response(rp.lengths, density=rp.density, mode=mode, w0=rp.w0, alpha=ALPHA, delta=DELTA,
                                 realisations=rp.realisations, duration=rp.duration(mode),
                                 equilibrate=rp.equilibrate, seed=rp.seed(mode) + 100 * (self.seed - 1),
                                 executor=self.executor, workers=self.workers, store=folder / f"M{mode}",
                                 progress=self.progress)
            write_json(folder / f"M{mode}.json", m.to_dict())  # the record, as examples/response_scan.py writes it
            measured.append(m)
            self.say(f"figR M = {mode} (k lambda = {m.k_mean_free_path:.3g}): n1/W = {m.n_response:.5f} +- "
                     f"{m.n_response_err:.1e} (Enskog {m.theory['enskog']['n_response']:.5f}), T1/W = "
                     f"{m.T_response:.4f} +- {m.T_response_err:.1e} (Enskog {m.theory['enskog']['T_response']:.4f})")
        measured.sort(key=lambda m: m.k)
        records = [m.to_dict() for m in measured]  # JSON-safe: a missing error is None
        n0, dim = records[0]["density"], len(rp.lengths)
        # the hydrostatic balance p1 = p_n n1 + p_T T1 = -n0 W with the Enskog equation of state,
        # per realisation (the n1 and T1 of one realisation are correlated)
        eos = DeltaModel(ALPHA, DELTA, n0, dim=dim, pressure="enskog").reference_state()
        hydrostatic, hydrostatic_err = [], []
        for m in measured:
            p = m.profiles
            n_odd, _ = odd_even(p["n_plus"].values, p["n_minus"].values, m.w0)
            T_odd, _ = odd_even(p["T_plus"].values, p["T_minus"].values, m.w0)
            h = -(eos.p_n * n_odd + eos.p_T * T_odd) / n0
            hydrostatic.append(float(h.mean()))
            hydrostatic_err.append(float(h.std(ddof=1) / math.sqrt(h.size)) if h.size > 1 else None)

        def ratio(q: str, gas: str) -> tuple[list, list]:
            values, errors = [], []
            for rec in records:
                md, err, theory = rec[f"{q}_response"], rec[f"{q}_response_err"], rec["theory"][gas][f"{q}_response"]
                values.append(md / theory if theory and md is not None else None)
                errors.append(err / abs(theory) if theory and md is not None and err is not None else None)
            return values, errors

        def ratio_to(q: str, theory: list) -> tuple[list, list]:
            values, errors = [], []
            for rec, t in zip(records, theory, strict=True):
                md, err = rec[f"{q}_response"], rec[f"{q}_response_err"]
                values.append(md / t if t and md is not None else None)
                errors.append(err / abs(t) if t and md is not None and err is not None else None)
            return values, errors

        get = lambda key: [rec[key] for rec in records]  # noqa: E731
        table: dict[str, Any] = {
            "modes": get("mode"), "k": get("k"), "k_lambda": get("k_mean_free_path"),
            "n_response": get("n_response"), "n_response_err": get("n_response_err"),
            "T_response": get("T_response"), "T_response_err": get("T_response_err")}
        for gas in ("ideal", "enskog"):
            table[f"n_theory_{gas}"] = [rec["theory"][gas]["n_response"] for rec in records]
            table[f"T_theory_{gas}"] = [rec["theory"][gas]["T_response"] for rec in records]
        for q in ("n", "T"):
            table[f"ratio_{q}_md_enskog"], table[f"ratio_{q}_md_enskog_err"] = ratio(q, "enskog")
        table |= {"hydrostatic": hydrostatic, "hydrostatic_err": hydrostatic_err,
                  "n_even": get("n_even"), "n_even_err": get("n_even_err"),
                  "T_even": get("T_even"), "T_even_err": get("T_even_err"),
                  "n_second": get("n_second"), "n_second_err": get("n_second_err"),
                  "temperature_md": get("temperature"), "temperature_md_err": get("temperature_err"),
                  "duration": get("duration"), "equilibrate": get("equilibrate"), "seed": get("seed"),
                  "events": get("events")}
        # the homogeneous gas's velocity distribution (its Sonine coefficients feed the kinetic line
        # "kinetic, MD's F"), measured once and kept (a rerun reads it back)
        distribution = self._response_distribution(rp, folder, records[0]["n_particles"])
        # the theory's lines on a fine k grid and the free-streaming (collisionless) limits
        mean_free_path = records[0]["k_mean_free_path"] / records[0]["k"]
        k_fine = np.geomspace(min(table["k"]) / 1.5, max(table["k"]) * 1.5, 200)
        k_md = np.asarray(table["k"], dtype=float)
        cell = float(records[0].get("cell_size", 1.0))  # the theory measured as MD measures: on its cells
        fine = theory_lines(k_fine, density=n0, dim=dim, distribution=distribution, alpha=ALPHA, delta=DELTA,
                            cell_size=cell)
        curves = {name: (k_fine * mean_free_path, r.n1, r.T1) for name, r in fine.items()}
        for name, at in theory_lines(k_md, density=n0, dim=dim, distribution=distribution, alpha=ALPHA,
                                     delta=DELTA, cell_size=cell).items():
            if at.closure != "kinetic":
                continue
            key = name.replace("-", "_")
            table[f"n_theory_{key}"], table[f"T_theory_{key}"] = at.n1.tolist(), at.T1.tolist()
            table[f"q_theory_{key}"] = at.q.tolist()
            table[f"stress_anisotropy_{key}"] = at.stress_anisotropy.tolist()
            for q in ("n", "T"):
                table[f"ratio_{q}_md_{key}"], table[f"ratio_{q}_md_{key}_err"] = ratio_to(q, table[f"{q}_theory_{key}"])
        ideal = response(k_fine[:1], DeltaModel(ALPHA, DELTA, n0, dim=dim))  # the first-Sonine limit, ideal gas
        free_streaming = {"first Sonine": (ideal.n1_free_streaming, ideal.T1_free_streaming),
                          "MD's F": (distribution["n1_free_streaming"] * n0 / distribution["temperature"],
                                     distribution["T1_free_streaming"])}
        table |= {"n_free_streaming_md": free_streaming["MD's F"][0], "T_free_streaming_md": free_streaming["MD's F"][1],
                  "distribution": {key: v for key, v in distribution.items() if key != "rows"}}
        free_streaming_first = free_streaming["first Sonine"]
        events = int(sum(table["events"]))
        entry = json_safe(table | {
            "n_free_streaming": free_streaming_first[0], "T_free_streaming": free_streaming_first[1],
            "pressure_derivatives_enskog": {"p_n": eos.p_n, "p_T": eos.p_T},
            "lengths": list(rp.lengths), "density": n0, "n_particles": records[0]["n_particles"], "w0": rp.w0,
            "alpha": ALPHA, "delta": DELTA, "realisations": rp.realisations, "mean_free_path": mean_free_path,
            "response_preset": {"name": self.preset_name, **asdict(rp)}, "events_total": events,
            "wall_seconds": float(sum(rec["wall_seconds"] for rec in records))})
        lists = [k for k, v in table.items() if isinstance(v, list)]
        write_json(folder / "distribution.json", distribution)
        write_netcdf(xr.Dataset(
            {k: ("mode", np.array([none_to_nan(v) for v in entry[k]], dtype=float)) for k in lists if k != "modes"},
            coords={"mode": ("mode", np.asarray(entry["modes"], dtype=int))},
            attrs={"grainflow_version": __version__, "preset": self.preset_name, "lengths": list(rp.lengths),
                   "density": n0, "w0": rp.w0, "alpha": ALPHA, "delta": DELTA, "mean_free_path": mean_free_path,
                   "n_free_streaming": free_streaming_first[0], "T_free_streaming": free_streaming_first[1],
                   "p_n_enskog": eos.p_n, "p_T_enskog": eos.p_T}), folder / "response.nc")
        box = " x ".join(f"{v:g}" for v in rp.lengths)
        title = (f"Fig. R ({self.preset_name} preset): the gas's own response to one mode W = +-{rp.w0:g} cos(k x) "
                 f"(odd part), {box} box of the Delta-model gas (alpha {ALPHA}, Delta {DELTA}, N = "
                 f"{entry['n_particles']}), {rp.realisations} realisations per sign per mode, {events:.2g} events")
        entry["figures"] = _save_both(plot_response, entry, curves, free_streaming, stem=self.out / "figR_response",
                                      title=title)
        return entry

    def _response_distribution(self, rp, folder, n_particles: int) -> dict:
        """The velocity distribution of Fig. R's gas, homogeneous, in a square (cubic) box of the
        same N and density (`experiments.homogeneous.velocity_distribution`, 4 seeds x
        rp.distribution_duration); read back from folder/distribution.json when that file was made
        with the same parameters."""
        from ..experiments.homogeneous import velocity_distribution
        from ..io import read_json

        dim = len(rp.lengths)
        side = float(round((n_particles / rp.density) ** (1 / dim)))
        seeds = [rp.seed_base + 1000 + i + 100 * (self.seed - 1) for i in range(4)]
        path = folder / "distribution.json"
        if path.exists():
            stored = read_json(path)
            if (stored.get("lengths") == [side] * dim and stored.get("seeds") == seeds
                    and stored.get("duration") == rp.distribution_duration):
                return stored
        self.say(f"figR: the homogeneous gas's velocity distribution ({' x '.join([f'{side:g}'] * dim)} box, "
                 f"4 seeds x {rp.distribution_duration:g})")
        return velocity_distribution([side] * dim, density=rp.density, alpha=ALPHA, delta=DELTA, seeds=seeds,
                                     equilibrate=min(2000.0, rp.distribution_duration),
                                     duration=rp.distribution_duration)

    def kinetics(self) -> dict:
        from ..theory.kinetics import alpha_scan
        from .plotting import plot_kinetics_scan
        keys = ("T_st", "a2", "xi", "gamma")
        scan = alpha_scan(np.linspace(0.5, 0.99, 25), DELTA, 0.028)[list(keys)]
        write_netcdf(scan, self.out / "kinetics_alpha_scan.nc")
        figs = _save_both(plot_kinetics_scan, scan["alpha"].values, {k: scan[k].values.tolist() for k in keys},
                          stem=self.out / "kinetics_alpha_scan",
                          title=f"The kinetic theory of the simulated gas (no counterpart in the paper): Delta model, "
                                f"Delta = {DELTA}, n = 0.028")
        return {"paper_gas": DeltaModel(ALPHA, DELTA, 0.028).as_dict(), "figures": figs}


def hydro_column(ratios) -> dict[float, tuple[float | None, str]]:
    """Per Lx/Ly: u_kin of the steady state of the full hydrodynamic equations (64 x 16 per
    120 x 30, scaled with Lx), or None where the solver fails, and the solver's status
    (a worker task: no files, no printing)."""
    from ..experiments.convection import default_hydro_shape
    from ..hydro import SolverError, steady_state
    from ..theory.periodic import two_mode_potential

    solved: dict[float, tuple[float | None, str]] = {}
    for r in ratios:
        lx = r * LY
        model = DeltaModel(ALPHA, DELTA, round(25 * r) / (lx * LY))
        shape = default_hydro_shape((lx, LY))
        try:
            ds = steady_state(two_mode_potential((lx, LY), W0), (lx, LY), model, n0=model.density, shape=shape)
            solved[r] = (float(ds.attrs["u_kin"]), "converged")
        except SolverError as exc:
            solved[r] = (None, str(exc))
    return solved

"""summary.md: the numbers of summary.json in tables a person reads. A number with its
error is printed to the error (`numbers.format_with_error`, the report's rule)."""

from __future__ import annotations

from .numbers import format_with_error, value_and_error


def none_to_nan(v):
    return float("nan") if v is None else v


def _figK_markdown(fk: dict) -> list[str]:
    def pm(v, e):
        return format_with_error(v, e)

    lines = ["## Fig. K: the hydrodynamic limit (MD against both theories as the box grows)", "",
             "Mode amplitudes A = sum(j . s) / sum(n |s|^2) on the MD cells, the same function for MD and "
             "both theories; MD errors from the spread between realisations (jackknife). Durations: each "
             "box starts with the preset's realisations and is extended (same seeds) until the measured "
             "relative error of the MD mode amplitude reaches the target (the count is set by the spread "
             "measured in the first realisations, never by the theory). Equilibration: measured by four pilot "
             "realisations from the same kind of initial state: for the density, the temperature and the flow, "
             "the settling time after which each stays within 3 sigma of its plateau and the e-folding time tau "
             "of its envelope (the gas sloshes in the well: damped oscillations); discarded: the latest "
             "settling time + 2 tau. Kn = l / Ly with l the kinetic theory's mean free path at the mean "
             "density; Kn hill at the lowest density of the hydro state.", "",
             "| W0 | Lx x Ly | N | Kn | Kn hill (hydro) | R x duration | equilibrate (tau) | u_kin MD | O(W0^2) | hydro "
             "| A_MD rel. err | MD/hydro | MD/O(W0^2) | corr(MD, hydro) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in fk["records"]:
        md, hy = r["md"], r["hydro"] or {}
        tau = r["relaxation_time"]
        lines.append(
            f"| {r['w0']:g} | {r['lengths'][0]:g} x {r['lengths'][1]:g} | {r['n_particles']} | {r['knudsen']:.3f} | "
            f"{pm(hy.get('knudsen_hill'), None)} | {r['realisations']} x {r['duration']:g} | "
            f"{r['equilibrate_used']:g} ({'-' if tau is None else f'{tau:.3g}'}) | "
            f"{pm(md['u_kin'], md['u_kin_err'])} | {r['perturbative']['u_kin']:.3g} | {pm(hy.get('u_kin'), None)} | "
            f"{100 * (md.get('mode_amplitude_relative_err') or float('nan')):.1f} % | "
            f"{pm(r['ratio_md_hydro'], r['ratio_md_hydro_err'])} | "
            f"{pm(r['ratio_md_perturbative'], r['ratio_md_perturbative_err'])} | "
            f"{pm(md.get('correlation_hydro'), md.get('correlation_hydro_err'))} |")
    lines.append("")
    lines += ["### The coefficients: the gas's own response to the two modes", "",
              "Eq. (heatlin) gives rho_k = g_k W0 with g_k = gamma / (1 + xi^2 k^2), and the O(W0^2) flow is "
              "proportional to g_kx - g_ky. By the first form of Eq. (rhodef) rho_k = n_k - c W0 with c the "
              "same for both modes, so g_kx - g_ky = (n_kx - n_ky) / W0 is measured from the density alone, "
              "without any coefficient (n_k: cosine coefficients of n on the cells). The second form goes "
              "through the temperature and needs the equation of state and mu/kappa (first Sonine); xi and "
              "gamma come from it. The same function on the theories' fields (the perturbative ones return "
              "the kinetic values exactly). 'refit' = MD mode amplitude / (O(W0^2) amplitude x the MD gas's "
              "(g_kx - g_ky) / the kinetic one). Meaningful at weak W0.", "",
              "| W0 | Ly | (g_kx - g_ky) MD | kinetic | hydro | MD/kinetic | MD via T | xi MD via T | xi kin. "
              "| gamma MD via T | gamma kin. | MD / O(W0^2) | MD / O(W0^2) refit |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in fk["records"]:
        m, p = r["md"]["response"], r["perturbative"]["response"]
        h = (r["hydro"] or {}).get("response") or {}
        lines.append(
            f"| {r['w0']:g} | {r['lengths'][1]:g} | {pm(m['g_difference'], m['g_difference_err'])} | "
            f"{p['g_difference']:.3g} | {pm(h.get('g_difference'), None)} | "
            f"{pm(r.get('response_ratio_md_kinetic'), r.get('response_ratio_md_kinetic_err'))} | "
            f"{pm(m['g_difference_temperature'], m['g_difference_temperature_err'])} | "
            f"{pm(m['xi'], m['xi_err'])} | {p['xi']:.3g} | {pm(m['gamma'], m['gamma_err'])} | {p['gamma']:.3g} | "
            f"{pm(r['ratio_md_perturbative'], r['ratio_md_perturbative_err'])} | "
            f"{pm(r.get('ratio_md_perturbative_rescaled'), r.get('ratio_md_perturbative_rescaled_err'))} |")
    for w0, fc in (fk.get("fitted_coefficients") or {}).items():
        lines += ["", f"xi and gamma of the MD gas from its sources in {fc['boxes']} boxes at W0 = {w0} "
                  f"({fc['fit']}): xi = {pm(fc['xi'], fc['xi_err'])} (first Sonine {fc['xi_kinetic']:.3g}), "
                  f"gamma = {pm(fc['gamma'], fc['gamma_err'])} (first Sonine {fc['gamma_kinetic']:.4g})."]
    lines += ["", "### The equation of state of the well", "",
              "The hydrodynamics with the Enskog hard-disk pressure (transport still dilute) against the ideal "
              "gas, and the MD well:", "",
              "| W0 | Ly | n_max MD | n_max hydro (ideal) | n_max hydro (Enskog) | MD/hydro (ideal) | "
              "MD/hydro (Enskog) |", "|---|---|---|---|---|---|---|"]
    for r in fk["records"]:
        hy, he = r["hydro"] or {}, r.get("hydro_enskog") or {}
        lines.append(f"| {r['w0']:g} | {r['lengths'][1]:g} | {r['md']['density_max']:.3g} | "
                     f"{pm(hy.get('density_max'), None)} | {pm(he.get('density_max'), None)} | "
                     f"{pm(r['ratio_md_hydro'], r['ratio_md_hydro_err'])} | "
                     f"{pm(r.get('ratio_md_hydro_enskog'), r.get('ratio_md_hydro_enskog_err'))} |")
    lines.append("")
    for key, name in (("extrapolated_ratio_md_hydro", "MD / hydro"),
                      ("extrapolated_ratio_md_perturbative", "MD / O(W0^2)")):
        for w0, ex in fk.get(key, {}).items():
            lines.append(f"- {name}, W0 = {w0}, Kn -> 0: {pm(ex['value'], ex['err'])} ({ex['fit']})")
    lines.append("")
    return lines


def _figR_markdown(fr: dict) -> list[str]:
    def pm(key, i):
        return format_with_error(fr[key][i], fr[key + "_err"][i])

    kinetic = "n_theory_kinetic" in fr  # the kinetic lines (summaries written before them lack them)
    box = " x ".join(f"{v:g}" for v in fr["lengths"])
    lines = ["## Fig. R: the gas's own response to one mode of W", "",
             f"W = +-{fr['w0']:g} cos(k x) in a {box} box (N = {fr['n_particles']}, n0 = {fr['density']:.4g}, "
             f"lambda = {fr['mean_free_path']:.4g}); the odd part of the measured cosine coefficients, "
             f"{fr['realisations']} realisations per sign; NS = Navier-Stokes, first Sonine"
             + ("; kinetic = the BGK response (exact in k), with the first-Sonine F and with MD's F, as MD "
                "realises and measures W (on its cells)" if kinetic else "")
             + f". Free streaming: n1/W = {fr['n_free_streaming']:.5f}, T1/W = {fr['T_free_streaming']:.4f}. "
             "p1/(-n0 W) with the Enskog pressure (1: the hydrostatic balance). Even part at k: zero for one mode "
             "(a check).", ""]
    extra = " kinetic | kinetic, MD's F |" if kinetic else ""
    header = (f"| M | k lambda | duration | n1/W MD | NS ideal | NS Enskog |{extra} MD/Enskog | T1/W MD | NS ideal "
              f"| NS Enskog |{extra} MD/Enskog | p1/(-n0 W) | n even part at k | events |")
    lines += [header, "|" + "---|" * (header.count("|") - 1)]
    for i, m in enumerate(fr["modes"]):
        n_kin = f" {fr['n_theory_kinetic'][i]:.5f} | {fr['n_theory_kinetic_md'][i]:.5f} |" if kinetic else ""
        T_kin = f" {fr['T_theory_kinetic'][i]:.4f} | {fr['T_theory_kinetic_md'][i]:.4f} |" if kinetic else ""
        lines.append(f"| {m} | {fr['k_lambda'][i]:.3f} | {fr['duration'][i]:g} | {pm('n_response', i)} | "
                     f"{fr['n_theory_ideal'][i]:.5f} | {fr['n_theory_enskog'][i]:.5f} |{n_kin} "
                     f"{pm('ratio_n_md_enskog', i)} | {pm('T_response', i)} | {fr['T_theory_ideal'][i]:.4f} | "
                     f"{fr['T_theory_enskog'][i]:.4f} |{T_kin} {pm('ratio_T_md_enskog', i)} | {pm('hydrostatic', i)} | "
                     f"{pm('n_even', i)} | {fr['events'][i]:.3g} |")
    lines.append("")
    return lines


def markdown(summary: dict) -> str:
    """summary.md: the summary's numbers as tables and lines, figure by figure."""
    lines = [f"# grainflow reproduce ({summary['preset']} preset, grainflow {summary['grainflow_version']})", ""]
    f1 = summary.get("fig1")
    if f1:
        lines += ["## Fig. 1: u_kin versus Lx/Ly, MD against theory (units sigma, sqrt(T_init/m))", "",
                  f"{f1['realisations']} realisations x ({f1['equilibrate']:g} transient + {f1['duration']:g} "
                  f"measured) per aspect ratio; {f1['events']:.3g} events in {f1['wall_seconds']:.0f} s.", "",
                  "| Lx/Ly | N | u_kin MD | +- | along theory mode | theory | MD/theory | Re | Ma | Kn | density contrast |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        ratio_errs = f1.get("ratio_md_over_theory_err") or [None] * len(f1["aspect_ratios"])
        for i, r in enumerate(f1["aspect_ratios"]):
            u_md, u_md_err = value_and_error(f1["u_kin_md"][i], f1["u_kin_md_err"][i])
            lines.append(
                f"| {r:g} | {f1['n_particles'][i]} | {u_md} | {u_md_err} | "
                f"{format_with_error(f1['u_kin_md_mode'][i], f1['u_kin_md_mode_err'][i])} | "
                f"{f1['u_kin_theory'][i]:.3e} | "
                f"{format_with_error(f1['ratio_md_over_theory'][i], ratio_errs[i])} | "
                f"{f1['reynolds'][i]:.1e} | {f1['mach'][i]:.1e} | "
                f"{f1['knudsen'][i]:.2f} | {f1['density_contrast'][i]:.2f} |")
        if f1.get("u_kin_hydro") is not None:
            lines += ["", "Nonlinear hydrodynamics (same boxes): " + ", ".join(
                f"{r:g}: {'-' if u is None else f'{u:.3e}'}"
                for r, u in zip(f1["aspect_ratios"], f1["u_kin_hydro"], strict=False))]
        lines.append("")
    for key, title in (("figA", "Fig. A: u_kin versus xi"), ("fig2", "Fig. 2: Janus intruder"),
                       ("figE", "Fig. E: active particle")):
        f = summary.get(key)
        if f:
            lines += [f"## {title}", ""]
            lines += [f"- {k}: {v:.4g}" for k, v in f.items() if isinstance(v, float)]
            lines.append("")
    fb = summary.get("figB")
    if fb:
        lines += ["## Fig. B: flow patterns, MD against theory", "",
                  "| Lx/Ly | correlation | noise-corrected | mode amplitude MD/theory |", "|---|---|---|---|"]
        for r, v in fb.items():
            if r == "figures":
                continue
            amp = v["mode_amplitude_ratio"]
            lines.append(f"| {r} | {v['correlation']:.2f} | {v['correlation_noise_corrected']:.2f} | "
                         f"{'-' if amp is None else f'{amp:.2f}'} |")
        lines.append("")
    fc = summary.get("figC")
    if fc:
        lines += ["## Fig. C: square box", "",
                  f"u_kin = {format_with_error(fc['u_kin_md'], fc['u_kin_md_err'])}; along the rectangular-box "
                  f"mode {format_with_error(fc['u_kin_md_mode'], fc['u_kin_md_mode_err'])}; correlation with its "
                  f"diagonal mirror image {fc['diagonal_mirror_correlation']:+.2f}", ""]
    k = summary.get("kinetics")
    if k:
        g = k["paper_gas"]
        lines += ["## Kinetic theory of the simulated gas", "",
                  ", ".join(f"{key} = {g[key]:.5g}" for key in ("T_st", "a2", "xi", "gamma", "eta0") if key in g), ""]
    if summary.get("fig2md"):
        lines += ["## Fig. 2 in MD: the held Janus intruder", "",
                  "V_md = -(mean gas velocity) along the axis (z); errors from blocks of all realisations.", "",
                  "| n | surface | xi/R | Kn = l/R | V_z MD | +- | V_z theory | MD/theory | V_z first order | "
                  "MD/(theory + first order) | force_z (0 expected) |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in summary["fig2md"]:
            v, v_err = value_and_error(r["velocity"][2], r["velocity_err"][2])
            lines.append(f"| {r['density']:.3g} | {r['boundary']} | {r['xi'] / r['radius']:.3g} | {r['knudsen']:.2f} | "
                         f"{v} | {v_err} | {r['velocity_theory'][2]:.3e} | "
                         f"{format_with_error(r.get('ratio'), r.get('ratio_err'))} | "
                         f"{(r.get('velocity_first_order') or [0, 0, 0])[2]:.3e} | "
                         f"{format_with_error(r.get('ratio_total'), r.get('ratio_total_err'))} | "
                         f"{format_with_error(r['force'][2], r['force_err'][2])} |")
        lines.append("")
    if summary.get("figR"):
        lines += _figR_markdown(summary["figR"])
    if summary.get("figK"):
        lines += _figK_markdown(summary["figK"])
    lines += [f"Total wall time {summary['wall_seconds']:.0f} s.", ""]
    return "\n".join(lines)

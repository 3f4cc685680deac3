"""results/index.html: one page a user opens after `make demo`.

Every figure of the summary with a caption in plain words (what is plotted, which preset,
how much MD went into it), its key numbers with their errors, the paper's corresponding
statement and whether the measurement agrees, and links to the data (NetCDF). Plain HTML
with one inline style sheet: no script, no server; images and data are relative links,
so the page renders from disk wherever the results folder is moved.

Every number on the page carries `data-key` (its path in summary.json, "/"-separated,
list indices as numbers) and `data-value` (the value as written there), so a reader or
a test can check the page against summary.json.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from ..estimators.flow import FEW_SAMPLES
from ..io import atomic_write_bytes
from .numbers import format_value, format_with_error, value_and_error

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; max-width: 1100px; margin: 2em auto;
       padding: 0 1em; color: #222; line-height: 1.45; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 2.2em; border-bottom: 1px solid #ccc; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.92em; color: #444; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.92em; }
td, th { border: 1px solid #ddd; padding: 0.25em 0.6em; text-align: left; }
td.number { font-family: ui-monospace, monospace; text-align: right; }
td.few { color: #c33; }
.verdict { padding: 0.5em 0.8em; border-left: 4px solid #888; background: #f7f7f7; }
.agrees { border-color: #2a7; } .disagrees { border-color: #c33; } .open { border-color: #c90; }
nav a { margin-right: 0.8em; } .data a { margin-right: 0.8em; }
"""


def _lookup(summary: dict, key: str) -> Any:
    value: Any = summary
    for part in key.split("/"):
        value = value[int(part)] if isinstance(value, list) else value[part]
    return value


def _fmt(value: Any) -> str:
    """A number without an error (4 significant digits, `numbers.format_value`), a flag,
    a count or a word; a number with its error is `numbers.format_with_error`."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return format_value(value)
    return html.escape(str(value))


@dataclass
class Number:
    """One row: a label, the summary key of the value and (optionally) of its error."""

    label: str
    key: str
    err: str | None = None
    #: summary key of the effective number of independent samples the error rests on
    samples: str | None = None


@dataclass
class Entry:
    """What the page says about one figure. The page writes `paper` after "The paper:" and
    `verdict` after "The measurement:", so neither starts with those words."""

    title: str
    caption: str
    numbers: list[Number]
    #: the paper's statement (a quotation, or its content in a few words)
    paper: str
    verdict: str
    status: str  # "agrees", "disagrees" or "open"
    images: list[str] = field(default_factory=list)
    data: list[str] = field(default_factory=list)


_MISSING = object()


def _value(summary: dict, key: str) -> Any:
    try:
        return _lookup(summary, key)
    except (KeyError, IndexError, TypeError):
        return _MISSING


def _cell(summary: dict, key: str | None, css: str = "number", text: str | None = None) -> str:
    """The number at `key`, shown as `text` (default: `_fmt` of it)."""
    if key is None:
        return "<td></td>"
    value = _value(summary, key)
    if value is _MISSING:
        return "<td>-</td>"
    return (f'<td class="{css}" data-key="{html.escape(key)}" data-value="{html.escape(repr(value))}">'
            f"{_fmt(value) if text is None else html.escape(text)}</td>")


def _value_cells(summary: dict, n: Number) -> str:
    """The value and its error cells, both printed to the error (`numbers.value_and_error`)."""
    if n.err is None:
        return _cell(summary, n.key) + "<td></td>"
    value, err = _value(summary, n.key), _value(summary, n.err)
    if value is _MISSING or err is _MISSING or isinstance(value, bool) or isinstance(err, bool):
        return _cell(summary, n.key) + _cell(summary, n.err)
    v_text, e_text = value_and_error(value, err)
    return _cell(summary, n.key, text=v_text) + _cell(summary, n.err, text=e_text)


def _samples_cell(summary: dict, key: str | None) -> str:
    """The effective samples behind an error; fewer than FEW_SAMPLES is said in words."""
    value = _value(summary, key) if key is not None else _MISSING
    few = isinstance(value, int | float) and value < FEW_SAMPLES
    note = f" (fewer than {FEW_SAMPLES}: the error itself is uncertain)" if few else ""
    return _cell(summary, key, "number few" if few else "number") + f"<td>{note}</td>"


def _within(value, err, sigmas: float = 2.0) -> bool | None:
    if value is None or err is None or not (math.isfinite(value) and math.isfinite(err)) or err <= 0:
        return None
    return abs(value) <= sigmas * err


def _preset_words(summary: dict) -> str:
    d = summary.get("preset_description") or {}
    return f"the {summary.get('preset', '?')} preset ({d.get('description', '')})"


# --- one function per figure: the caption, the numbers, the paper's statement, the verdict ---

def _fig1(s: dict) -> Entry:
    f = s["fig1"]
    i4 = f["aspect_ratios"].index(4.0) if 4.0 in f["aspect_ratios"] else len(f["aspect_ratios"]) - 1
    r, e = f["ratio_md_over_theory"][i4], f["ratio_md_over_theory_err"][i4]
    agree = None if r is None or e is None or e > 0.5 else abs(r - 1) <= 2 * e  # e > 0.5: too noisy to tell
    status = "open" if agree is None else ("agrees" if agree else "disagrees")
    md = [u for u in f["u_kin_md"][1:]]
    grows = all(a <= b for a, b in zip(md, md[1:], strict=False))
    numbers = []
    for i, a in enumerate(f["aspect_ratios"]):
        numbers += [Number(f"u_kin MD, Lx/Ly = {a:g}", f"fig1/u_kin_md/{i}", f"fig1/u_kin_md_err/{i}"),
                    Number(f"u_kin theory, Lx/Ly = {a:g}", f"fig1/u_kin_theory/{i}")]
    numbers.append(Number("MD / theory at Lx/Ly = 4", f"fig1/ratio_md_over_theory/{i4}",
                          f"fig1/ratio_md_over_theory_err/{i4}"))
    numbers.append(Number("Knudsen number at Lx/Ly = 4", f"fig1/knudsen/{i4}"))
    verdict = (f"u_kin from MD {'grows' if grows else 'does not grow monotonically'} with Lx/Ly over the "
               f"rectangular boxes. In absolute units, MD / theory at Lx/Ly = 4 is {format_with_error(r, e)}: "
               + ("consistent with 1." if agree else "not 1: MD flows faster than the O(W0^2) theory at this "
                  "Knudsen number (Fig. K follows the ratio as the box grows)." if agree is False else
                  "too noisy to tell (a longer preset resolves it)."))
    return Entry("Fig. 1: u_kin versus the aspect ratio, MD against the perturbative theory",
                 f"The kinetic flow speed u_kin (Eq. ukin, units sigma sqrt(T_init/m)) of the paper's gas (alpha 0.85, "
                 f"Delta 0.1643, n 0.028, W0 = 2) in Lx x 30 boxes: MD ensemble means with standard errors "
                 f"({f['realisations']} realisations x {f['duration']:g} time units per box, {f['events']:.3g} events) "
                 f"against the perturbative theory with the kinetic theory's coefficients. From {_preset_words(s)}.",
                 numbers, "\"The upper plot shows the growth of u_kin (in arbitrary units) with the aspect ratio "
                 "Lx/Ly extracted from Molecular Dynamics, consistently with the perturbative prediction\" (Fig. 1): "
                 "a comparison of shapes, not of absolute speeds.", verdict, status)


def _phoresis(s: dict, key: str, name: str, paper: str) -> Entry:
    f = s[key]
    small, law = f.get("slope_small_xi"), f.get("law_small_xi")
    converged = f.get("slope_small_xi_converged")
    verdict = (f"Maximum at xi/R = {_fmt(f['xi_at_max'])} (refined on the solver; grid point "
               f"{_fmt(f.get('xi_at_max_grid'))}). Small xi: local slope {_fmt(small)} at xi/R = 0.01, "
               f"the law is xi^{_fmt(law)} ({'reached' if converged else 'approached slowly, not reached at 0.01'}); "
               f"the paper's xi^2 does not hold: the xi^2 term vanishes for this W. Large xi: local slope "
               f"{_fmt(f.get('slope_large_xi'))}, law xi^{_fmt(f.get('law_large_xi'))}.")
    return Entry(f"{'Fig. 2' if key == 'fig2' else 'Fig. E'}: {name}, |V| versus xi/R",
                 f"The theory's phoretic speed |V| (units W0^2 gamma/eta, R = 1) of {name} versus the screening "
                 "length xi/R, from the harmonic expansion with the scaled-Bessel Green function; dashed: power "
                 "laws fitted over the first and last decade. Theory only (no MD).",
                 [Number("xi/R at the maximum", f"{key}/xi_at_max"), Number("|V| at the maximum", f"{key}/speed_max"),
                  Number("local slope at xi/R = 0.01", f"{key}/slope_small_xi"),
                  Number("known law, small xi", f"{key}/law_small_xi"),
                  Number("converged to it", f"{key}/slope_small_xi_converged"),
                  Number("local slope at xi/R = 100", f"{key}/slope_large_xi"),
                  Number("known law, large xi", f"{key}/law_large_xi")],
                 paper, verdict, "disagrees" if law == 3.0 else "open")


def _fig2(s: dict) -> Entry:
    return _phoresis(s, "fig2", "the Janus intruder W = W0 e^{-r/R}(1 + cos theta)",
                     "\"Self-phoretic translation velocity |V| ... as a function of the ratio xi/R ... The dashed "
                     "lines are the expected asymptotic behaviors\" (Fig. 2); the text gives V ~ xi^2 for xi << R.")


def _figE(s: dict) -> Entry:
    return _phoresis(s, "figE", "the active particle, activity A0 (1 + cos theta)",
                     "Fig. E: correlation-induced self-phoresis of an active particle, the same machinery with "
                     "W -> delta mu.")


def _figA(s: dict) -> Entry:
    f = s["figA"]
    ok = f.get("slope_small_xi_converged") and f.get("slope_large_xi_converged")
    return Entry("Fig. A (right): u_kin versus xi, two-mode potential, Lx/Ly = 4",
                 "The perturbative theory's u_kin (gamma = eta0 = W0 = 1) versus the screening length xi from the "
                 "spectral solver (points) and the closed form Eq. (ukinpart) (line). Theory only.",
                 [Number("xi at the maximum (refined)", "figA/xi_at_max"), Number("u_kin at the maximum", "figA/u_kin_max"),
                  Number("local slope at xi = 0.01", "figA/slope_small_xi"), Number("law", "figA/law_small_xi"),
                  Number("local slope at xi = 1e4", "figA/slope_large_xi"), Number("law", "figA/law_large_xi")],
                 "u_kin ~ xi^2 for small xi and ~ xi^-2 for large xi.",
                 "Both laws are reached by the local slopes." if ok else "The local slopes have not converged.",
                 "agrees" if ok else "open")


def _figB(s: dict) -> Entry:
    f = s["figB"]
    ratios = [k for k in f if k != "figures"]
    numbers = []
    for r in ratios:
        numbers += [Number(f"pattern correlation MD-theory, Lx/Ly = {r} (noise corrected)",
                           f"figB/{r}/correlation_noise_corrected"),
                    Number(f"mode amplitude MD/theory, Lx/Ly = {r}", f"figB/{r}/mode_amplitude_ratio")]
    return Entry("Fig. B: the flow patterns, MD against the theory",
                 f"Ensemble-mean MD flows (reflection-symmetrised, smoothed for display) beside the theory's "
                 f"Eq. (upart) for Lx/Ly = 1.6 - 4. From {_preset_words(s)}.",
                 numbers, "Fig. B: MD and theory show the same convection rolls.",
                 "Compare the pattern correlations (1: the same pattern) and the amplitudes (1: the same speed).",
                 "open")


def _figC(s: dict) -> Entry:
    f = s["figC"]
    quiet = _within(f.get("u_kin_md_mode"), f.get("u_kin_md_mode_err"))
    return Entry("Fig. C: the square box",
                 f"The MD flow and density in the square box Lx = Ly = 30, where the O(W0^2) theory has no flow by "
                 f"symmetry. From {_preset_words(s)}.",
                 [Number("u_kin MD", "figC/u_kin_md", "figC/u_kin_md_err"),
                  Number("along the rectangular-box mode", "figC/u_kin_md_mode", "figC/u_kin_md_mode_err",
                         "figC/u_kin_md_mode_effective_samples" if "u_kin_md_mode_effective_samples" in f else None),
                  Number("correlation with its diagonal mirror image", "figC/diagonal_mirror_correlation")],
                 "In the square box the O(W^2) flow vanishes.",
                 "The flow along the rectangular mode is zero within 2 errors." if quiet else
                 "A flow along the rectangular mode is measured: beyond O(W0^2) or noise (see the errors).",
                 "agrees" if quiet else "open")


def _figK(s: dict) -> Entry:
    f = s["figK"]
    numbers = []
    for w0 in f["extrapolated_ratio_md_perturbative"]:
        numbers += [Number(f"MD / O(W0^2) theory at Kn -> 0, W0 = {w0}", f"figK/extrapolated_ratio_md_perturbative/{w0}/value",
                           f"figK/extrapolated_ratio_md_perturbative/{w0}/err"),
                    Number(f"MD / nonlinear hydrodynamics at Kn -> 0, W0 = {w0}",
                           f"figK/extrapolated_ratio_md_hydro/{w0}/value", f"figK/extrapolated_ratio_md_hydro/{w0}/err")]
    for i, r in enumerate(f["records"]):
        numbers.append(Number(f"MD / hydro, Ly = {r['lengths'][1]:g} (Kn {r['knudsen']:.3g}), W0 = {r['w0']:g}",
                              f"figK/records/{i}/ratio_md_hydro", f"figK/records/{i}/ratio_md_hydro_err",
                              f"figK/records/{i}/md/mode_amplitude_effective_samples"
                              if "mode_amplitude_effective_samples" in (r.get("md") or {}) else None))
    return Entry("Fig. K (no counterpart in the paper): where the theory holds, the box-size scan",
                 f"MD against both theories as the box grows (Knudsen number from 0.4 down), one estimator for all; "
                 f"the MD/theory ratios extrapolated to Kn -> 0. {sum(r['events'] for r in f['records']):.3g} events "
                 f"of MD, {_preset_words(s)}.",
                 numbers, "MD and theory compared in one box only (Kn 0.4).",
                 "See the extrapolated ratios: 1 within errors means the theory is recovered in the hydrodynamic "
                 "limit.", "open")


def _figO(s: dict) -> Entry:
    f = s["figO"]
    numbers = []
    for i, r in enumerate(f["aspect_ratios"]):
        numbers.append(Number(f"gain, xi = 3, Lx/Ly = {r:g}", f"figO/gain_xi3/{i}"))
        numbers.append(Number(f"gain, the paper's gas, Lx/Ly = {r:g}", f"figO/gain_paper_gas/{i}"))
    numbers.append(Number("u_kin of the optimum, square box, xi = 3 (the two-mode W gives 0)", "figO/u_kin_optimal_xi3/0"))
    numbers.append(Number("seconds per optimisation (median)", "figO/seconds_per_optimisation"))
    for i, x in enumerate(f.get("intruder_xi_over_R", [])):
        numbers.append(Number(f"intruder: |V| gain over the Janus W, xi/R = {x:g}", f"figO/intruder_gain/{i}"))
        numbers.append(Number(f"active particle: |V| gain over Fig. E's activity, xi/R = {x:g}",
                              f"figO/active_gain/{i}"))
    return Entry("Fig. O (no counterpart in the paper): the potential that drives the most flow",
                 f"Over band-limited W (Fourier modes <= {f['modes']}) of unit rms, the W with the largest O(W^2) u_kin "
                 "(theory.optimal: the flow's quadratic form from the solver's bilinear map, an ascent from several "
                 "starts, each result checked against the forward solver to 1e-10), against the paper's two-mode W "
                 "of the same rms; and the W of unit l2 norm over r > R (l <= 2, every m) with the fastest intruder against the "
                 "Janus W of the same norm. Theory only; the MD check is still to come.",
                 numbers, "Two worked examples (the two-mode W, the Janus intruder); which W flows most is not "
                 "asked.",
                 "Gains above 1 everywhere; in the square box, where the two-mode W drives no O(W^2) flow, the "
                 "optimum does.", "open")


def _kinetics(s: dict) -> Entry:
    g = "kinetics/paper_gas"
    return Entry("The kinetic theory of the simulated gas (no counterpart figure)",
                 "The Delta model's steady temperature, kurtosis a2, screening length xi and gamma versus alpha "
                 "(first Sonine, dilute), Delta = 0.1643, n = 0.028.",
                 [Number("T_st (alpha 0.85)", f"{g}/T_st"), Number("a2", f"{g}/a2"), Number("xi", f"{g}/xi"),
                  Number("gamma", f"{g}/gamma"), Number("eta0", f"{g}/eta0")],
                 "xi and gamma of the simulated gas, from the kinetic theory.",
                 "Computed (checked against MD in tests/theory/test_kinetics.py and the compare module).", "open")


def _fig2md(s: dict) -> Entry:
    records = s["fig2md"]
    numbers = []
    statuses = []
    for i, r in enumerate(records):
        tag = f"n = {r['density']:.3g}, {r['boundary']}, xi/R = {r['xi'] / r['radius']:.3g}, Kn = {r['knudsen']:.2f}"
        numbers += [Number(f"V_z MD ({tag})", f"fig2md/{i}/velocity/2", f"fig2md/{i}/velocity_err/2"),
                    Number(f"V_z from the measured density through the theory's Stokes step ({tag})",
                           f"fig2md/{i}/velocity_fields/2", f"fig2md/{i}/velocity_fields_err/2"),
                    Number(f"V_z theory, periodic box, {r.get('gas', 'ideal')} gas ({tag})",
                           f"fig2md/{i}/velocity_theory/2"),
                    Number(f"V_z theory, unbounded ({tag})", f"fig2md/{i}/velocity_theory_unbounded/2"),
                    Number(f"MD / theory ({tag})", f"fig2md/{i}/ratio", f"fig2md/{i}/ratio_err"),
                    Number(f"V_z first order, heat-flux creep ({tag})", f"fig2md/{i}/velocity_first_order/2"),
                    Number(f"V_z O(W^2) + first order ({tag})", f"fig2md/{i}/velocity_theory_total/2"),
                    Number(f"MD / (O(W^2) + first order) ({tag})", f"fig2md/{i}/ratio_total",
                           f"fig2md/{i}/ratio_total_err"),
                    Number(f"force on the held intruder, z (0 expected) ({tag})", f"fig2md/{i}/force/2",
                           f"fig2md/{i}/force_err/2")]
        if r.get("ratio") is not None and r.get("ratio_err") and r["ratio_err"] <= 0.5:  # else too noisy
            statuses.append(abs(r["ratio"] - 1) <= 2 * r["ratio_err"])
    status = "open" if not statuses else ("agrees" if all(statuses) else "disagrees")
    first = records[0]
    return Entry("Fig. 2 measured in MD (no counterpart in the paper): the held Janus intruder",
                 f"The Janus intruder held at the centre of a {first['box'][0]:g}^3 periodic box of the driven gas, "
                 f"grains bouncing off its surface; V_md = -(mean gas velocity) (the box's momentum balance makes "
                 f"the mean force on the held intruder vanish), errors from blocks of {first['realisations']} "
                 f"realisations x {first['duration']:g}; the theory's curve in absolute units. Preset "
                 f"{s.get('preset', '?')}; {sum(r['events'] for r in records):.3g} events.",
                 numbers, "Fig. 2 rests on theory alone: no simulation has tested it.",
                 "MD / theory along the axis (1 = agreement): "
                 + ", ".join(format_with_error(r["ratio"], r["ratio_err"])
                             + (" (too noisy to tell)" if not r.get("ratio_err") or r["ratio_err"] > 0.5 else "")
                             for r in records) + ".", status)


#: below this error a ratio MD / theory within 2 errors of 1 is an agreement (above it: too noisy to tell)
RESOLVED = 0.25


def _figR_sentence(f: dict, name: str, values: list, errors: list, against: str) -> tuple[str, bool | None]:
    """One sentence on the ratios `values` (with `errors`) against 1, and the verdict: False if
    any lies beyond 2 errors of 1, True if all lie within and some error is at most RESOLVED,
    None otherwise (too noisy, or no errors)."""
    kl = f["k_lambda"]
    ends = " and ".join(f"{format_with_error(values[i], errors[i])} at k lambda = {kl[i]:.3g}"
                        for i in sorted({0, len(kl) - 1}))
    rows = [(i, v, e) for i, (v, e) in enumerate(zip(values, errors, strict=True))
            if v is not None and e is not None and math.isfinite(v) and math.isfinite(e) and e > 0]
    if not rows:
        return f"{name}: {against} is {ends}, without errors to judge by.", None
    beyond = [(i, v, e) for i, v, e in rows if abs(v - 1) > 2 * e]
    if beyond:
        i, v, e = max(beyond, key=lambda r: abs(r[1] - 1))
        return (f"{name}: {against} is {ends}; beyond 2 errors of 1 at {len(beyond)} of {len(rows)} modes, the "
                f"largest deviation {v - 1:+.1%} ({abs(v - 1) / e:.0f} errors) at k lambda = {kl[i]:.3g}."), False
    if not any(e <= RESOLVED for _, _, e in rows):
        return (f"{name}: {against} is {ends}; within 2 errors of 1 at all {len(rows)} modes, but every error "
                f"exceeds {RESOLVED:.0%}: too noisy to tell."), None
    return f"{name}: {against} is {ends}; within 2 errors of 1 at all {len(rows)} modes.", True


def _figR(s: dict) -> Entry:
    f = s["figR"]
    kl = f["k_lambda"]
    numbers = []
    for i in sorted({0, len(kl) - 1}):
        tag = f"M = {f['modes'][i]}, k lambda = {kl[i]:.3g}"
        for q, name in (("n", "n1/W"), ("T", "T1/W")):
            numbers += [Number(f"{name} MD ({tag})", f"figR/{q}_response/{i}", f"figR/{q}_response_err/{i}"),
                        Number(f"{name} Navier-Stokes, Enskog gas ({tag})", f"figR/{q}_theory_enskog/{i}"),
                        Number(f"{name} Navier-Stokes, ideal gas ({tag})", f"figR/{q}_theory_ideal/{i}"),
                        Number(f"{name} MD / Enskog ({tag})", f"figR/ratio_{q}_md_enskog/{i}",
                               f"figR/ratio_{q}_md_enskog_err/{i}")]
            if "ratio_n_md_kinetic_md" in f:
                numbers += [Number(f"{name} kinetic, first-Sonine F ({tag})", f"figR/{q}_theory_kinetic/{i}"),
                            Number(f"{name} kinetic, MD's F ({tag})", f"figR/{q}_theory_kinetic_md/{i}"),
                            Number(f"{name} MD / kinetic with MD's F ({tag})", f"figR/ratio_{q}_md_kinetic_md/{i}",
                                   f"figR/ratio_{q}_md_kinetic_md_err/{i}")]
        numbers.append(Number(f"hydrostatic balance p1/(-n0 W), Enskog pressure ({tag})", f"figR/hydrostatic/{i}",
                              f"figR/hydrostatic_err/{i}"))
    numbers += [Number("n1/W, free streaming (the collisionless limit), first Sonine", "figR/n_free_streaming"),
                Number("T1/W, free streaming, first Sonine (= a2)", "figR/T_free_streaming")]
    if "T_free_streaming_md" in f:
        numbers += [Number("T1/W, free streaming of MD's F (2D: F(0)/F_M(0) - 1)", "figR/T_free_streaming_md"),
                    Number("a2 of MD's homogeneous gas", "figR/distribution/a2", "figR/distribution/a2_err"),
                    Number("a3 of MD's homogeneous gas", "figR/distribution/a3", "figR/distribution/a3_err")]
    n_text, n_ok = _figR_sentence(f, "n1/W", f["ratio_n_md_enskog"], f["ratio_n_md_enskog_err"], "MD / Enskog")
    T_text, T_ok = _figR_sentence(f, "T1/W", f["ratio_T_md_enskog"], f["ratio_T_md_enskog_err"], "MD / Enskog")
    h_text, _ = _figR_sentence(f, "The hydrostatic balance p1 = -n0 W with the Enskog pressure (p1 = p_n n1 + p_T T1)",
                               f["hydrostatic"], f["hydrostatic_err"], "p1/(-n0 W)")
    sentences = [n_text, T_text]
    if "ratio_n_md_kinetic_md" in f:
        # the verdict is the best theory's: the kinetic response with MD's own distribution
        kn_text, n_ok = _figR_sentence(f, "n1/W", f["ratio_n_md_kinetic_md"], f["ratio_n_md_kinetic_md_err"],
                                       "MD / kinetic (MD's F)")
        kT_text, T_ok = _figR_sentence(f, "T1/W", f["ratio_T_md_kinetic_md"], f["ratio_T_md_kinetic_md_err"],
                                       "MD / kinetic (MD's F)")
        sentences += [kn_text, kT_text]
    # both responses must agree for an agreement; either one off is a disagreement
    status = "disagrees" if False in (n_ok, T_ok) else ("agrees" if n_ok and T_ok else "open")
    rp = f.get("response_preset") or {}
    durations = sorted(set(f["duration"]))
    durations_text = " to ".join(format_value(d) for d in sorted({durations[0], durations[-1]}))
    box = " x ".join(f"{v:g}" for v in f["lengths"])
    return Entry("Fig. R (no counterpart in the paper): the gas's own response to W",
                 f"How the density and the temperature of the driven gas (alpha {f['alpha']:g}, Delta {f['delta']:g}, "
                 f"N = {f['n_particles']} grains in a {box} periodic box, n0 = {f['density']:.4g}) follow one Fourier "
                 f"mode of the potential, W = +-{f['w0']:g} cos(k x), one mode per pair of MD ensembles: n1_k/W_k and "
                 f"T1_k/W_k are the parts of the measured cosine coefficients odd in the sign of W, plotted against "
                 f"k lambda (lambda = {f['mean_free_path']:.3g}, the mean free path). Points: MD with standard errors "
                 f"from {f['realisations']} realisations per sign, {durations_text} time units each; lines: the "
                 f"Navier-Stokes, first-Sonine response of the ideal and of the Enskog gas, and the kinetic (BGK, exact "
                 f"in k) response of the Enskog gas with the first-Sonine distribution and with MD's own (its measured "
                 f"a2, a3, a4); dashed: the free-streaming (collisionless) limits. {f['events_total']:.3g} events; preset "
                 f"{rp.get('name', s.get('preset', '?'))} ({rp.get('description', '')}).",
                 numbers, "Every theory of the paper and of grainflow uses the Navier-Stokes, first-Sonine "
                 "response of the gas, n1_k/W_k = -(gamma/(1 + xi^2 k^2) + s) and T1_k/W_k = -(n0 + p_n n1_k/W_k)/p_T "
                 "(Eqs. rhobvp, rhodef and the hydrostatic balance); no figure measures it.",
                 " ".join((*sentences, h_text)), status)


ENTRIES: dict[str, Callable[[dict], Entry]] = {
    "fig1": _fig1, "figB": _figB, "figC": _figC, "figA": _figA, "fig2": _fig2, "figE": _figE, "figO": _figO,
    "fig2md": _fig2md, "figR": _figR, "figK": _figK, "kinetics": _kinetics,
}


def _files(out: Path, entry_key: str, value: Any) -> tuple[list[str], list[str]]:
    """The figure's PNGs and its NetCDF files, relative to `out`."""
    figures = value.get("figures", []) if isinstance(value, dict) else (value[0].get("figures", []) if value else [])
    pngs = []
    for f in figures:
        p = Path(f)
        if p.suffix == ".png":
            pngs.append(p.name if p.parent.resolve() == out.resolve() else str(p))
    stems = {Path(p).stem for p in pngs}
    data = sorted(p.name for p in out.glob("*.nc") if p.stem in stems or p.stem.startswith(entry_key + "_"))
    if entry_key in ("fig1", "figB", "figC"):
        data += sorted(p.name for p in out.glob("md_fields_*.nc"))
    if entry_key == "fig2md":
        data += sorted(str(p.relative_to(out)) for p in (out / "fig2md").glob("fields_*.nc"))
    if entry_key == "figR" and (out / "figR" / "response.nc").exists():
        data.append("figR/response.nc")
    return pngs, data


def write_report(out, summary: dict) -> Path:
    """Write out/index.html for `summary` (the content of out/summary.json)."""
    out = Path(out)
    sections, nav = [], []
    for key, build in ENTRIES.items():
        if key not in summary or not summary[key]:
            continue
        entry = build(summary)
        entry.images, entry.data = _files(out, key, summary[key])
        nav.append(f'<a href="#{key}">{html.escape(entry.title.split(":")[0])}</a>')
        rows = "\n".join(f"<tr><td>{html.escape(n.label)}</td>{_value_cells(summary, n)}"
                         f"{_samples_cell(summary, n.samples) if n.samples else '<td></td><td></td>'}</tr>"
                         for n in entry.numbers)
        images = "\n".join(f'<img src="{html.escape(p)}" alt="{html.escape(entry.title)}">' for p in entry.images)
        data = " ".join(f'<a href="{html.escape(p)}">{html.escape(p)}</a>' for p in entry.data)
        sections.append(f"""
<section id="{key}">
<h2>{html.escape(entry.title)}</h2>
<figure>{images}<figcaption>{html.escape(entry.caption)}</figcaption></figure>
<table><tr><th>quantity</th><th>value</th><th>standard error</th><th>independent samples</th><th></th></tr>
{rows}
</table>
<p><b>The paper:</b> {html.escape(entry.paper)}</p>
<p class="verdict {entry.status}"><b>The measurement:</b> {html.escape(entry.verdict)}</p>
<p class="data"><b>Data:</b> {data or "-"}</p>
</section>""")
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>grainflow results ({html.escape(str(summary.get("preset", "")))} preset)</title>
<style>{STYLE}</style></head>
<body>
<h1>grainflow: the paper's figures, reproduced and measured</h1>
<p>Preset <b>{html.escape(str(summary.get("preset", "?")))}</b>
({html.escape(str((summary.get("preset_description") or {}).get("description", "")))}),
grainflow {html.escape(str(summary.get("grainflow_version", __version__)))},
wall time {_fmt(summary.get("wall_seconds"))} s. Numbers are those of
<a href="summary.json">summary.json</a> (also <a href="summary.md">summary.md</a>); errors are one standard
error from independent realisations or blocks.</p>
<nav>{" ".join(nav)}</nav>
{"".join(sections)}
</body></html>
"""
    path = out / "index.html"
    atomic_write_bytes(path, page.encode())
    return path

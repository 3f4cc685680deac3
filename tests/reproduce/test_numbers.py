"""The report's numbers and words (issue 34, item 8): every number with an error is printed
to its error by one rule (grainflow.reproduce.numbers), on the page and in summary.md, and
no text the page can show doubles a word ("The paper: The paper", "of the the"). Built
from synthetic summaries that reach every branch of the entries: no MD is run."""

import copy
import itertools
import math
import re
from html.parser import HTMLParser

import pytest

from grainflow.reproduce import write_report
from grainflow.reproduce.numbers import format_value, format_with_error, rounded, value_and_error
from grainflow.reproduce.presets import PHORESIS_PRESETS, PRESETS, RESPONSE_PRESETS
from grainflow.reproduce.report import ENTRIES
from grainflow.reproduce.summary import markdown

NAN, INF = float("nan"), float("inf")

CASES = [
    # two significant digits of the error, the value to the same decimal place
    (3.581, 0.3817, "3.58 +- 0.38"),
    (-3.581, 0.3817, "-3.58 +- 0.38"),
    (3.581, 0.03817, "3.581 +- 0.038"),
    (1.0, 0.0996, "1.00 +- 0.10"),  # the error rounds up to 0.10: two digits, not 0.100
    (42.0, 1.0, "42.0 +- 1.0"),
    (12345.6, 380.0, "12350 +- 380"),
    # small: plain decimals down to 1e-3, then one shared exponent
    (0.002491, 0.000268, "0.00249 +- 0.00027"),
    (0.0009876, 0.0000268, "(9.88 +- 0.27)e-4"),
    (2.491e-6, 2.68e-7, "(2.49 +- 0.27)e-6"),
    (-2.491e-6, 2.68e-7, "(-2.49 +- 0.27)e-6"),
    (3.089e-4, 1.2e-5, "(3.09 +- 0.12)e-4"),
    # large: plain decimals below 1e5, then one shared exponent
    (98765.4, 12.3, "98765 +- 12"),
    (1.234567e7, 3.4e4, "(1.2346 +- 0.0034)e7"),
    (6.02e23, 1.1e21, "(6.020 +- 0.011)e23"),
    # the error larger than the value: the error's exponent, the value to its place
    (0.0123, 0.38, "0.01 +- 0.38"),
    (-0.001, 0.3, "0.00 +- 0.30"),  # no "-0.00"
    (1e-6, 3e-4, "(0.0 +- 3.0)e-4"),
    (2.0, 37.0, "2 +- 37"),
    (5.0, 5.0, "5.0 +- 5.0"),
    (0.0, 0.25, "0.00 +- 0.25"),
    (3, 1, "3.0 +- 1.0"),  # integers are numbers too
    # no usable error: the value with 4 significant digits
    (3.581, None, "3.581"),
    (3.581, NAN, "3.581"),
    (3.581, -0.1, "3.581"),  # a negative standard error is none
    (3.581, 0.0, "3.581 +- 0"),  # exact
    (3.581, 0, "3.581 +- 0"),
    (3.581, INF, "3.581 +- inf"),
    (2.491e-6, None, "2.491e-06"),
    (123456.0, None, "1.235e+05"),
    (-0.5, None, "-0.5"),
    # no usable value
    (None, 0.1, "-"),
    (NAN, 0.1, "-"),
    (None, None, "-"),
    (INF, 0.1, "inf +- 0.1"),
]


@pytest.mark.parametrize(("value", "error", "text"), CASES)
def test_a_number_is_printed_to_its_error(value, error, text):
    assert format_with_error(value, error) == text


@pytest.mark.parametrize(("value", "error", "cells"), [
    (3.581, 0.3817, ("3.58", "0.38")),
    (2.491e-6, 2.68e-7, ("2.49e-6", "0.27e-6")),  # the shared exponent on both cells
    (3.581, None, ("3.581", "-")),
    (3.581, NAN, ("3.581", "-")),
    (3.581, 0.0, ("3.581", "0")),
    (3.581, INF, ("3.581", "inf")),
    (None, 0.1234, ("-", "0.12")),
])
def test_the_table_cells_follow_the_same_rule(value, error, cells):
    assert value_and_error(value, error) == cells


@pytest.mark.parametrize(("value", "error"), [
    (v, e) for v, e in itertools.product([3.581, -2.2e-9, 7.7e11, 0.0, 1.0], [0.3817, 0.000999, 1.5e-11, 4.4e12, 9.96])
    if e > 1e-9 * abs(v)])  # (a relative error below 1e-9 would print digits beyond a double's)
def test_two_significant_digits_and_the_same_decimal_place(value, error):
    """The rule on a grid of cases: the error has two significant digits, the value ends at
    the same decimal place, and both are the numbers rounded (within half that place)."""
    v, e, exponent = rounded(value, error)
    scale = 10.0 ** (exponent or 0)
    digits = e.replace(".", "").lstrip("0")
    assert len(digits) == 2, (e, exponent)
    assert len(v.partition(".")[2]) == len(e.partition(".")[2])
    place = 10.0 ** -len(e.partition(".")[2]) * scale
    if "." not in e:  # a whole-number error: its last digit's place
        place = 10.0 ** (len(e) - 2) * scale
    assert abs(float(e) * scale - error) <= 0.5 * place * (1 + 1e-9)
    assert abs(float(v) * scale - value) <= 0.5 * place * (1 + 1e-9)
    assert exponent is None or exponent == math.floor(math.log10(max(abs(float(v) * scale), float(e) * scale)))


def test_a_value_alone_has_four_significant_digits():
    assert [format_value(x) for x in (3.58149, 1234567.0, 2.0, None, NAN, INF, -INF)] == \
        ["3.581", "1.235e+06", "2", "-", "-", "inf", "-inf"]


# --- the page and summary.md from synthetic summaries ---------------------------------------

def _fig1(ratio, err, growing=True):
    ratios = [1.0, 1.6, 2.0, 3.0, 4.0]
    u = [1e-5, 2e-5, 3e-5, 5e-5, 7e-5] if growing else [1e-5, 4e-5, 3e-5, 5e-5, 2e-5]
    return {"aspect_ratios": ratios, "u_kin_md": u, "u_kin_md_err": [3.817e-6] * 5,
            "u_kin_theory": [0.0, 1.5e-5, 2.9e-5, 4.4e-5, 7.1e-5],
            "ratio_md_over_theory": [None, 1.3, 1.0, 1.1, ratio], "ratio_md_over_theory_err": [None, 0.5, 0.2, 0.1, err],
            "u_kin_md_mode": [1e-6, 1.9e-5, 2.8e-5, 4.6e-5, 6.6e-5], "u_kin_md_mode_err": [2.5e-6] * 5,
            "u_kin_hydro": [None, 1e-5, 2e-5, 3e-5, 3.1e-5], "reynolds": [1e-3] * 5, "mach": [1e-4] * 5,
            "knudsen": [0.4] * 5, "density_contrast": [8.1] * 5, "n_particles": [25, 40, 50, 75, 100],
            "realisations": 8, "equilibrate": 1e4, "duration": 3e5, "events": 1.3e9, "wall_seconds": 120.0,
            "figures": []}


def _phoresis(law, converged):
    return {"xi_at_max": 0.8513, "xi_at_max_grid": 0.8, "speed_max": 0.0123, "slope_small_xi": 2.93,
            "law_small_xi": law, "slope_small_xi_converged": converged, "slope_large_xi": -1.01,
            "law_large_xi": -1.0, "slope_large_xi_converged": True, "figures": []}


def _figK_record(w0, ly):
    md = {"u_kin": 3.1e-4, "u_kin_err": 2.7e-5, "mode_amplitude_relative_err": 0.09, "correlation_hydro": 0.93,
          "correlation_hydro_err": 0.0213, "density_max": 0.31, "mode_amplitude_effective_samples": 12.0,
          "response": {"g_difference": 0.0123, "g_difference_err": 0.00123, "g_difference_temperature": 0.011,
                       "g_difference_temperature_err": 0.002, "xi": 3.3, "xi_err": 0.41, "gamma": 0.52,
                       "gamma_err": 0.034}}
    hydro = {"knudsen_hill": 2.1, "u_kin": 3.0e-4, "density_max": 0.29, "response": {"g_difference": 0.012}}
    return {"w0": w0, "lengths": [4 * ly, ly], "n_particles": int(ly * ly * 0.11), "knudsen": 12 / ly,
            "realisations": 8, "duration": 1e5, "equilibrate_used": 2e3, "relaxation_time": 310.0, "events": 1e9,
            "md": md, "hydro": hydro, "hydro_enskog": {"density_max": 0.3},
            "perturbative": {"u_kin": 7.1e-4, "response": {"g_difference": 0.013, "xi": 3.0, "gamma": 0.5}},
            "ratio_md_hydro": 1.033, "ratio_md_hydro_err": 0.0917, "ratio_md_perturbative": 0.4366,
            "ratio_md_perturbative_err": 0.0388, "response_ratio_md_kinetic": 0.95,
            "response_ratio_md_kinetic_err": 0.1, "ratio_md_perturbative_rescaled": 0.46,
            "ratio_md_perturbative_rescaled_err": 0.04, "ratio_md_hydro_enskog": 1.01, "ratio_md_hydro_enskog_err": 0.09}


def _fig2md(ratio, err):
    return {"density": 0.2, "boundary": "no-slip", "xi": 5.46, "radius": 6.0, "knudsen": 0.61,
            "velocity": [1e-6, -2e-6, 4.81e-4], "velocity_err": [1e-5, 1e-5, 1.38e-4],
            "velocity_fields": [0.0, 0.0, 4.2e-4], "velocity_fields_err": [0.0, 0.0, 9.9e-5],
            "velocity_theory": [0.0, 0.0, 4.0e-4], "velocity_theory_unbounded": [0.0, 0.0, 5.0e-4],
            "ratio": ratio, "ratio_err": err, "force": [0.0, 0.0, 1.2e-3], "force_err": [0.0, 0.0, 3.4e-3],
            "box": [24.0, 24.0, 24.0], "realisations": 4, "duration": 7e4, "events": 2.5e9, "gas": "enskog"}


#: Fig. R's MD / Enskog ratios and their errors at k lambda = 0.09, 0.3, 0.99, by the verdict they make
FIGR_CASES = {
    "disagrees": ([0.9904, 0.97498, 0.9582], [0.0017, 0.00081, 0.0036], [1.53, 1.544, 1.827], [0.16, 0.023, 0.085]),
    "agrees": ([1.001, 0.9991, 1.0023], [0.0017, 0.0011, 0.0036], [1.05, 0.98, 1.1], [0.16, 0.05, 0.085]),
    "noisy": ([0.8, 1.2, 0.92], [0.13, 0.3, 0.076], [2.9, 0.5, 2.0], [1.71, 0.9, 1.17]),
    "no errors": ([0.99, 0.98, 0.97], [None] * 3, [1.5, 1.5, 1.8], [None] * 3),
    "one mode": ([0.9582], [0.0036], [1.827], [0.085]),
}


def _figR(case="disagrees"):
    n_ratio, n_err, T_ratio, T_err = FIGR_CASES[case]
    m = len(n_ratio)
    pick = (lambda v: v[-m:])  # noqa: E731  (the one-mode case: the largest k)
    n_enskog, T_enskog = pick([-0.02538, -0.02476, -0.02449]), pick([-0.0085, -0.0316, -0.0417])
    return {"modes": pick([3, 10, 33]), "k": pick([0.0071, 0.0237, 0.0781]), "k_lambda": pick([0.09, 0.3, 0.99]),
            "n_response": [r * t for r, t in zip(n_ratio, n_enskog, strict=True)],
            "n_response_err": [None if e is None else e * abs(t) for e, t in zip(n_err, n_enskog, strict=True)],
            "T_response": [r * t for r, t in zip(T_ratio, T_enskog, strict=True)],
            "T_response_err": [None if e is None else e * abs(t) for e, t in zip(T_err, T_enskog, strict=True)],
            "n_theory_ideal": pick([-0.02775, -0.02702, -0.0267]), "n_theory_enskog": n_enskog,
            "T_theory_ideal": pick([-0.0097, -0.0358, -0.0472]), "T_theory_enskog": T_enskog,
            "ratio_n_md_enskog": n_ratio, "ratio_n_md_enskog_err": n_err,
            "ratio_T_md_enskog": T_ratio, "ratio_T_md_enskog_err": T_err,
            "hydrostatic": pick([0.9952, 0.99373, 0.9961]), "hydrostatic_err": pick([0.00047, 0.00094, 0.002]),
            "n_even": pick([-1.6e-5, 1.1e-5, -5.2e-5]), "n_even_err": pick([2.7e-5, 2.6e-5, 8.7e-5]),
            "T_even": pick([0.001, 0.002, 0.0035]), "T_even_err": pick([0.003, 0.002, 0.0033]),
            "n_second": pick([0.004, 0.0039, 0.0039]), "n_second_err": pick([0.0003, 0.0003, 0.0003]),
            "temperature_md": pick([0.9988] * 3), "temperature_md_err": pick([0.0003] * 3),
            "duration": pick([1e5, 1e5, 12000.0]), "equilibrate": pick([6131.15, 1000.0, 1000.0]),
            "seed": pick([38, 45, 68]), "events": pick([3.15e9, 3.0e9, 3.85e8]),
            "n_free_streaming": -0.02654, "T_free_streaming": -0.05284,
            "pressure_derivatives_enskog": {"p_n": 1.0933, "p_T": 0.02923}, "lengths": [2654.0, 30.0],
            "density": 0.028, "n_particles": 2229, "w0": 0.2, "alpha": 0.85, "delta": 0.1643, "realisations": 4,
            "mean_free_path": 12.67, "response_preset": {"name": "quick", "description": "2654 x 30 box, modes 33 .. 3"},
            "events_total": 1.6e10, "wall_seconds": 1941.0, "figures": []}


def summary(preset="quick", fig1=(1.0, 0.1, True), ok_slopes=True, law=3.0, converged=False, quiet=True,
            fig2md=((1.2, 0.3),), figR="disagrees") -> dict:
    """A summary with every figure, its verdict-deciding numbers as given."""
    paper_gas = {"T_st": 0.99911, "a2": 0.0123, "xi": 3.1, "gamma": 0.51, "eta0": 0.21}
    s = {"preset": preset, "preset_description": {"description": PRESETS[preset].description},
         "grainflow_version": "0.0.test", "wall_seconds": 123.4,
         "fig1": _fig1(*fig1),
         "figB": {r: {"correlation": 0.8, "correlation_noise_corrected": 0.9, "mode_amplitude_ratio": 1.1}
                  for r in ("1.6", "2", "3", "4")} | {"figures": []},
         "figC": {"u_kin_md": 2.2e-5, "u_kin_md_err": 4.4e-6, "u_kin_md_mode": 1e-6 if quiet else 3e-5,
                  "u_kin_md_mode_err": 2.5e-6, "u_kin_md_mode_effective_samples": 6.0,
                  "diagonal_mirror_correlation": 0.12, "figures": []},
         "figA": {"xi_at_max": 1.87, "u_kin_max": 0.031, "slope_small_xi": 1.999, "law_small_xi": 2.0,
                  "slope_large_xi": -1.998, "law_large_xi": -2.0, "slope_small_xi_converged": ok_slopes,
                  "slope_large_xi_converged": True, "figures": []},
         "fig2": _phoresis(law, converged), "figE": _phoresis(law, not converged),
         "figO": {"aspect_ratios": [1.0, 2.0], "gain_xi3": [None, 2.5], "gain_paper_gas": [None, 2.1],
                  "u_kin_optimal_xi3": [0.012, 0.034], "seconds_per_optimisation": 0.8, "modes": 2,
                  "intruder_xi_over_R": [0.5, 2.0], "intruder_gain": [1.3, 1.4], "active_gain": [1.1, 1.2],
                  "figures": []},
         "figK": {"records": [_figK_record(2.0, 30.0), _figK_record(0.5, 120.0)],
                  "extrapolated_ratio_md_hydro": {"2": {"value": 1.02, "err": 0.0712, "fit": "linear in Kn"}},
                  "extrapolated_ratio_md_perturbative": {"2": {"value": 0.42, "err": 0.0456, "fit": "linear in Kn"}},
                  "fitted_coefficients": {"2": {"boxes": 2, "fit": "least squares", "xi": 3.4, "xi_err": 0.37,
                                                "xi_kinetic": 3.1, "gamma": 0.5123, "gamma_err": 0.0412,
                                                "gamma_kinetic": 0.51}},
                  "figures": []},
         "kinetics": {"paper_gas": paper_gas, "figures": []},
         "fig2md": [_fig2md(*r) for r in fig2md], "figR": _figR(figR)}
    return s


VARIANTS = [dict(preset=p) for p in PRESETS] + [
    dict(fig1=f, ok_slopes=ok, law=law, converged=c, quiet=q, fig2md=m)
    for f, ok, law, c, q, m in itertools.product(
        [(1.0, 0.1, True), (2.0, 0.1, False), (1.0, 0.8, True), (None, None, True)], [True, False], [3.0, 2.0],
        [True, False], [True, False], [((1.2, 0.3),), ((3.0, 0.3), (1.0, 0.9)), ((None, None),)])] + [
    dict(figR=case) for case in FIGR_CASES]

#: a word or a two-word phrase said twice in a row ("of the the", "The paper: The paper")
DOUBLED = re.compile(r"\b([A-Za-z]+(?:\s+[A-Za-z]+)?)[\s:,;]+\1\b", re.IGNORECASE)


def _doubled(text: str) -> list[str]:
    return [m.group(0) for m in DOUBLED.finditer(text)]


def test_the_doubled_word_detector():
    assert _doubled("the speed of the the Janus intruder") == ["the the"]
    assert _doubled("The paper: The paper: u_kin ~ xi^2") == ["The paper: The paper"]
    assert _doubled("Lx x Ly, e^{-r/R}, xi/R = 0.5 .. 3, 1 - 1, that is the theory") == []


class Text(HTMLParser):
    """The visible text of a page, and its number cells (data-key -> the text shown)."""

    def __init__(self):
        super().__init__()
        self.parts, self.cells, self._key, self._skip = [], {}, None, False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self._skip = tag in ("style", "title")
        if tag == "td" and "data-key" in a:
            self._key = a["data-key"]

    def handle_endtag(self, tag):
        self._skip, self._key = False, None if tag == "td" else self._key

    def handle_data(self, data):
        if self._skip:
            return
        self.parts.append(data)
        if self._key is not None:
            self.cells[self._key] = self.cells.get(self._key, "") + data


@pytest.mark.parametrize("variant", VARIANTS, ids=lambda v: ",".join(f"{k}={v[k]}" for k in v))
def test_no_verdict_or_claim_doubles_a_word(variant):
    s = summary(**variant)
    for key, build in ENTRIES.items():
        entry = build(s)
        for field in ("title", "caption", "paper", "verdict"):
            text = getattr(entry, field)
            assert not _doubled(text), (key, field, _doubled(text), text)
        # the page writes "The paper:" and "The measurement:" before them
        assert not entry.paper.lower().startswith("the paper"), (key, entry.paper)
        assert not entry.verdict.lower().startswith("the measurement"), (key, entry.verdict)


def test_the_page_shows_no_doubled_word_and_every_number_to_its_error(tmp_path):
    s = summary(fig1=(1.3817, 0.03817, True))
    s["figK"]["records"][1]["ratio_md_hydro_err"] = None
    write_report(tmp_path, s)
    page = Text()
    page.feed((tmp_path / "index.html").read_text())
    text = " ".join(" ".join(page.parts).split())
    assert not _doubled(text), _doubled(text)
    assert "The paper: The paper" not in text and "of the the" not in text
    assert text.count("The paper:") == len(ENTRIES)
    # the value and error cells of the tables, both to the error
    assert page.cells["fig1/u_kin_md/4"] == "7.00e-5" and page.cells["fig1/u_kin_md_err/4"] == "0.38e-5"
    assert page.cells["fig1/ratio_md_over_theory/4"] == "1.382" and page.cells["fig1/ratio_md_over_theory_err/4"] == "0.038"
    assert page.cells["figK/records/0/ratio_md_hydro"] == "1.033"  # 1.033 +- 0.092
    assert page.cells["figK/records/0/ratio_md_hydro_err"] == "0.092"
    assert page.cells["figK/records/1/ratio_md_hydro"] == "1.033"  # no error: 4 significant digits
    assert page.cells["figK/records/1/ratio_md_hydro_err"] == "-"
    assert page.cells["figA/xi_at_max"] == "1.87"  # no error: the value, 4 significant digits
    # and in the verdicts
    assert "MD / theory at Lx/Ly = 4 is 1.382 +- 0.038" in text
    assert "MD / theory along the axis (1 = agreement): 1.20 +- 0.30." in text
    assert page.cells["figR/ratio_n_md_enskog/0"] == "0.9904" and page.cells["figR/ratio_n_md_enskog_err/0"] == "0.0017"
    assert page.cells["figR/n_response/2"] == "-0.023466" and page.cells["figR/n_response_err/2"] == "0.000088"
    assert "n1/W: MD / Enskog is 0.9904 +- 0.0017 at k lambda = 0.09 and 0.9582 +- 0.0036 at k lambda = 0.99" in text
    assert "the largest deviation +82.7% (10 errors) at k lambda = 0.99" in text  # T1/W


@pytest.mark.parametrize(("case", "status", "words"), [
    ("disagrees", "disagrees", "beyond 2 errors of 1 at 3 of 3 modes, the largest deviation -4.2% (12 errors)"),
    ("agrees", "agrees", "within 2 errors of 1 at all 3 modes."),
    ("noisy", "open", "too noisy to tell"),
    ("no errors", "open", "without errors to judge by"),
    ("one mode", "disagrees", "MD / Enskog is 0.9582 +- 0.0036 at k lambda = 0.99; beyond 2 errors of 1 at 1 of 1"),
])
def test_the_response_verdict_comes_from_the_data(case, status, words):
    entry = ENTRIES["figR"](summary(figR=case))
    assert entry.status == status and words in entry.verdict, entry.verdict


def test_summary_md_prints_every_number_to_its_error():
    s = summary()
    s["figC"]["u_kin_md_mode"] = 1.2345e-6
    text = markdown(s)
    assert "| 4 | 100 | 7.00e-5 | 0.38e-5 | (6.60 +- 0.25)e-5 |" in text  # fig1's row
    assert "| 1.00 +- 0.10 |" in text  # its MD / theory, now with the error
    assert "u_kin = (2.20 +- 0.44)e-5; along the rectangular-box mode (1.2 +- 2.5)e-6" in text  # fig C
    assert "| 4.8e-4 | 1.4e-4 |" in text and "| 0.0012 +- 0.0034 |" in text  # fig2md: V_z, the force
    assert "| 1.033 +- 0.092 |" in text and "| 0.930 +- 0.021 |" in text  # fig K: MD/hydro, correlation
    assert "gamma = 0.512 +- 0.041" in text and "xi = 3.40 +- 0.37" in text
    assert "- MD / hydro, W0 = 2, Kn -> 0: 1.020 +- 0.071 (linear in Kn)" in text
    # no number with an error left in the old form (a value with more digits than its error)
    assert "| 3 | 0.090 | 100000 | -0.025136 +- 0.000043 | -0.02775 | -0.02538 | 0.9904 +- 0.0017 |" in text  # Fig. R
    assert not re.search(r"\d\.\d{3,}e?-?\d* \+- \d\.\de", text)


def test_the_phoresis_presets_are_worded_without_doubles():
    for p in list(PRESETS.values()) + list(PHORESIS_PRESETS.values()) + list(RESPONSE_PRESETS.values()):
        assert not _doubled(p.description), p.description
    s = summary()
    for preset in PRESETS:
        t = copy.deepcopy(s)
        t["preset"], t["preset_description"] = preset, {"description": PRESETS[preset].description}
        for build in ENTRIES.values():
            assert not _doubled(build(t).caption)

"""`grainflow reproduce`: every figure of the paper, its data and the numbers behind it.

Figures (PNG and PDF), data (NetCDF) and `summary.json` + `summary.md` under `out/`:

- fig1: u_kin versus Lx/Ly from MD ensembles against the perturbative theory in the
  same absolute units (kinetic-theory xi, gamma, eta0 of the simulated gas), and the
  MD flow beside the theory's for Lx/Ly = 4;
- figB: MD against theory flows for Lx/Ly = 1.6, 2, 3, 4; figC: the MD flow in the
  square box (no flow at O(W^2) by symmetry; what MD measures there is higher order);
- figA: u_kin versus xi for the two-mode potential with its asymptotic slopes;
- fig2, figE: self-phoretic speed of the Janus intruder and of the active particle;
- kinetics: the Delta model's steady state and transport coefficients versus alpha;
- figK: the hydrodynamic limit, MD against both theories as the box grows (Kn 0.4 to
  0.03), with the MD/theory ratios extrapolated to Kn -> 0 (`knudsen_scan`);
- fig2md, figR (not in "all"): the held Janus intruder in MD, and the gas's own response
  n1_k/W_k, T1_k/W_k to one mode of W in MD against the Navier-Stokes response.

MD ensembles are stored under `out/md/` (one resumable store per aspect ratio): a
rerun skips finished realisations, so an interrupted `--preset paper` continues.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

from .. import __version__
from ..errors import GrainflowInputError
from ..io import atomic_write_bytes, write_json
from .ensembles import EnsembleRecord, Ensembles, run_ensembles
from .figures import Reproduction
from .presets import ALPHA, ASPECT_RATIOS, DELTA, LY, PRESETS, W0, Preset, md_config
from .report import write_report
from .summary import markdown

FIGURES = ("fig1", "fig2", "figA", "figB", "figC", "figE", "kinetics", "figO", "figK", "fig2md", "figR")
#: what "all" makes: every figure but fig2md and figR, whose MD (~8 and ~30 min of the quick
#: preset here) would take `make demo` past 20 minutes; `reproduce fig2md` (figR) adds it to
#: the same summary
ALL = tuple(f for f in FIGURES if f not in ("fig2md", "figR"))

__all__ = ["ALL", "ALPHA", "ASPECT_RATIOS", "DELTA", "FIGURES", "LY", "PRESETS", "W0", "EnsembleRecord", "Ensembles",
           "Preset", "Reproduction", "md_config", "reproduce", "run_ensembles", "write_report"]


def reproduce(figure: str = "all", *, preset: str = "quick", out="results", scheduler: str | None = None,
              workers: int | None = None, seed: int = 1, progress: bool = True, hydro: bool | None = None) -> dict:
    """Regenerate `figure` (one of FIGURES, or "all": the figures of ALL) under `out`; returns the summary
    (also written to summary.json / summary.md, merged with earlier runs' entries)."""
    wanted = ALL if figure == "all" else (figure,)
    for f in wanted:
        if f not in FIGURES:
            raise GrainflowInputError(f"figure must be one of {', '.join(FIGURES)} or 'all', got {f!r}")
    t0 = time.perf_counter()
    job = Reproduction(out, preset, scheduler=scheduler, workers=workers, seed=seed, progress=progress, hydro=hydro)
    out = Path(out)
    summary_path = out / "summary.json"
    summary = {}
    if summary_path.exists():
        try:
            previous = json.loads(summary_path.read_text())
            if previous.get("preset") == preset:
                summary = previous  # keep the other figures of the same preset
        except ValueError:
            pass
    try:
        for f in wanted:
            job.say(f"[{f}]")
            summary[f] = getattr(job, f)()
    finally:
        job.close()
    summary.update(preset=preset, preset_description=asdict(PRESETS[preset]), grainflow_version=__version__,
                   wall_seconds=time.perf_counter() - t0)
    write_json(summary_path, summary)
    atomic_write_bytes(out / "summary.md", markdown(summary).encode())
    write_report(out, json.loads(summary_path.read_text()))  # the page shows exactly what summary.json holds
    job.say(f"summary written to {summary_path} and {out / 'summary.md'} ({summary['wall_seconds']:.0f} s)")
    return summary

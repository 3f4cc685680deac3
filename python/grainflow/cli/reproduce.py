"""`grainflow reproduce` and `grainflow demo`."""

from __future__ import annotations

import json
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from ._common import (
    JSON,
    console,
    emit,
    folder_option,
    guarded,
)


class Figure(str, Enum):
    fig1 = "fig1"
    fig2 = "fig2"
    figA = "figA"
    figB = "figB"
    figC = "figC"
    figE = "figE"
    kinetics = "kinetics"
    figO = "figO"
    figK = "figK"
    fig2md = "fig2md"
    figR = "figR"
    all = "all"


class PresetName(str, Enum):
    quick = "quick"
    paper = "paper"
    smoke = "smoke"


def reproduce(
    figure: Annotated[Figure, typer.Argument(help="which figure (or all)")] = Figure.all,
    preset: Annotated[PresetName, typer.Option(help="quick (minutes), paper (the paper's protocol), "
                                                    "smoke (seconds, pipeline check)")] = PresetName.quick,
    out: Annotated[Path, typer.Option("--out", help="results folder", callback=folder_option())] = Path("results"),
    scheduler: Annotated[Optional[str], typer.Option(help="Dask scheduler address for the MD ensembles")] = None,
    workers: Annotated[Optional[int], typer.Option(help="local processes (default: all cores)", min=1)] = None,
    seed: Annotated[int, typer.Option(help="master seed of the MD ensembles", min=0)] = 1,
    hydro: Annotated[Optional[bool], typer.Option("--hydro/--no-hydro", help="fig1's nonlinear-hydrodynamics "
                                                   "column (default: on for quick and paper, off for smoke)")] = None,
    open_report: Annotated[bool, typer.Option("--open", help="open results/index.html in the browser afterwards")] = False,
    as_json: JSON = False,
):
    """Regenerate the paper's figures (PNG, PDF), their data (NetCDF), summary.json / summary.md
    and the report index.html (every figure with its caption, numbers and the paper's claim)."""
    from ..reproduce import reproduce as run

    def work():
        summary = run(figure.value, preset=preset.value, out=out, scheduler=scheduler, workers=workers, seed=seed,
                      progress=not as_json, hydro=hydro)
        keep = (figure.value,) if figure.value != "all" else tuple(k for k in summary if k.startswith("fig")
                                                                  or k == "kinetics")
        return {"out": str(out), "preset": preset.value, "wall_seconds": summary["wall_seconds"],
                **{k: summary[k] for k in keep if k in summary}}

    result = guarded(work)
    report = Path(result["out"]) / "index.html"
    result["report"] = str(report)
    if as_json:
        typer.echo(json.dumps(result, default=float))
    else:
        console.print(f"figures, summary.json / summary.md and the report {report} written in "
                      f"{result['wall_seconds']:.0f} s")
    if open_report:
        open_in_browser(report)


def open_in_browser(page: Path) -> bool:
    """Open `page` in the user's browser if there is one; otherwise say where it is."""
    import webbrowser

    try:
        webbrowser.get()
    except webbrowser.Error:
        console.print(f"no browser found: open {page.resolve().as_uri()} yourself")
        return False
    return bool(webbrowser.open(page.resolve().as_uri()))


def demo(
    out: Annotated[Path, typer.Option("--out", help="results folder", callback=folder_option())] = Path("results"),
    as_json: JSON = False,
):
    """The main job: the paper's periodic-box theory with default settings, written under --out."""
    from ..reproduce.demo import run_demo

    emit(guarded(lambda: run_demo(out, progress=not as_json)), as_json, "grainflow demo")



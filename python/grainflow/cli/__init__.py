"""Command-line interface: `grainflow SUBCOMMAND --help`.

One module per command group; each only parses options and prints what the library
computes. Every subcommand that computes numbers accepts `--json` (one JSON object on
stdout, nothing else) and `--out FILE.nc` (an xarray Dataset as NetCDF with coordinates,
units and all parameters in its attributes).
"""

from __future__ import annotations

import typer

from .. import __version__
from . import compare, hydro, md, optimal, periodic, phoresis, reproduce, response, theory

app = typer.Typer(
    name="grainflow",
    help="Granular fluids in external potentials: perturbative theory, kinetic theory, phoresis, MD.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # plain click errors: one 'Error: ...' line naming the option, not a drawn panel
    rich_markup_mode=None,
)
app.add_typer(periodic.periodic_app, name="periodic")
app.add_typer(hydro.hydro_app, name="hydro")
app.add_typer(md.md_app, name="md")
app.add_typer(phoresis.phoresis_app, name="phoresis")
app.add_typer(optimal.optimal_app, name="optimal")
app.command()(theory.quiescent)
app.command()(theory.kinetics)
app.command()(compare.compare)
app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})(
    response.response)
app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})(
    response.distribution)
app.command(context_settings={"allow_extra_args": True, "ignore_unknown_options": True})(
    response.fluxes)
app.command()(reproduce.reproduce)
app.command()(reproduce.demo)


@app.command()
def version():
    """Print the grainflow version."""
    from .. import _core

    typer.echo(f"grainflow {__version__} (engine {_core.__version__})")


def main():  # console-script entry point
    app()


__all__ = ["app", "main"]

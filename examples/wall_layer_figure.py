"""Issue 36: the wall layer of a finished `phoresis md --out FOLDER` run of the pure dipole
W = W1 e^{-r/R} cos(theta) (R = 6, the 24^3 box, n = 0.2), drawn beside the first-order
Navier-Stokes theory at the wall (`theory.phoresis.first_order_velocity`): the temperature, the
tangential heat flux (test (a)), the slip against the heat-flux slip law, the force balance.

    python examples/wall_layer_figure.py runs/bb_wl docs/img/wall_layer_dipole3_bounce_back.png \\
        --w1 3 --alpha 0.85 --delta 0.1643 --boundary no-slip
"""

from __future__ import annotations

import argparse
from pathlib import Path

from grainflow.experiments.phoresis import wall_layer_of_store
from grainflow.potentials import dipole
from grainflow.reproduce.plotting import plot_wall_layer
from grainflow.theory.phoresis import first_order_velocity


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path)
    parser.add_argument("image", type=Path)
    parser.add_argument("--w1", type=float, default=3.0)
    parser.add_argument("--alpha", type=float, default=0.85)
    parser.add_argument("--delta", type=float, default=0.1643)
    parser.add_argument("--boundary", default="no-slip")
    args = parser.parse_args()
    layer, _ = wall_layer_of_store(args.folder)
    first = first_order_velocity(dipole(args.w1, 6.0), radius=6.0, box=24.0, alpha=args.alpha, delta=args.delta,
                                 density=0.2, boundary=args.boundary).to_dict()
    title = (f"The wall layer of the held dipole W1 = {args.w1:g} ({args.boundary} wall, alpha {args.alpha:g}) in "
             f"MD ({args.folder}, {layer.blocks} blocks, {layer.time:.3g} time units); dashed: the first-order "
             "Navier-Stokes theory at the wall")
    print(plot_wall_layer(layer, args.image, first_order=first, title=title))


if __name__ == "__main__":
    main()

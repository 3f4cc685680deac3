"""Self-phoresis in the periodic box: the import path `grainflow.theory.phoresis_cell`.
Its home is `grainflow.theory.phoresis.periodic_box`; this module re-exports its public names."""

from .phoresis.periodic_box import (
    ArrayFlow,
    CellPrediction,
    PeriodicStokeslet,
    W_at,
    array_drag,
    array_flow,
    cell_prediction,
    cell_rho,
    cell_velocity,
    fibonacci_sphere,
    grad_W,
    sangani_acrivos_drag,
    translation_flow,
)

__all__ = ["ArrayFlow", "CellPrediction", "PeriodicStokeslet", "W_at", "array_drag", "array_flow", "cell_prediction",
           "cell_rho", "cell_velocity", "fibonacci_sphere", "grad_W", "sangani_acrivos_drag", "translation_flow"]

"""Self-phoresis in the periodic box: the import path `grainflow.theory.phoresis_cell`.
Its home is `grainflow.theory.phoresis.periodic_box`; this module re-exports its public names."""

from .phoresis.periodic_box import (
    ArrayFlow,
    BoxPrediction,
    PeriodicStokeslet,
    W_at,
    array_drag,
    array_flow,
    box_prediction,
    box_rho,
    box_velocity,
    fibonacci_sphere,
    grad_W,
    sangani_acrivos_drag,
    translation_flow,
)

__all__ = ["ArrayFlow", "BoxPrediction", "PeriodicStokeslet", "W_at", "array_drag", "array_flow", "box_prediction",
           "box_rho", "box_velocity", "fibonacci_sphere", "grad_W", "sangani_acrivos_drag", "translation_flow"]

"""MD against both theories in one box: the import path `grainflow.compare`. Its home is
`grainflow.experiments.convection`; this module re-exports its public names."""

from .experiments.convection import (
    ESTIMATOR_KEYS,
    HYDRO_W0_MAX,
    LINEAR_RESPONSE_W0_MAX,
    Comparison,
    Potential,
    compare,
    default_hydro_shape,
    perturbative_fields,
    resolve_potential,
)
from .grids import spectral_sample
from .md.relaxation import (
    PILOT_DOUBLINGS,
    PILOT_FIRST_DURATION,
    PILOT_LENGTH_PER_LY,
    PILOT_REALISATIONS,
    PILOT_SEED_OFFSET,
    SETTLE_MULTIPLE,
    Relaxation,
    measure_relaxation,
    rounded_up,
)

__all__ = ["ESTIMATOR_KEYS", "HYDRO_W0_MAX", "LINEAR_RESPONSE_W0_MAX", "PILOT_DOUBLINGS", "PILOT_FIRST_DURATION",
           "PILOT_LENGTH_PER_LY", "PILOT_REALISATIONS", "PILOT_SEED_OFFSET", "SETTLE_MULTIPLE", "Comparison",
           "Potential", "Relaxation", "compare", "default_hydro_shape", "measure_relaxation", "perturbative_fields",
           "resolve_potential", "rounded_up", "spectral_sample"]

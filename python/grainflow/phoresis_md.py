"""Self-phoresis measured in MD and predicted for MD's box: the import path
`grainflow.phoresis_md`. Its home is `grainflow.experiments.phoresis`; this module
re-exports its public names."""

from .boundaries import BOUNDARIES
from .experiments.phoresis import (
    GASES,
    LAYERS,
    WALL_LAYER,
    FieldVelocity,
    PhoresisMeasurement,
    PhoresisPrediction,
    WallLayerMeasurement,
    cell_geometry,
    cell_potential,
    creep_from_profiles,
    elastic_gas,
    is_equilibrium,
    legendre_profiles,
    md_cell_fields,
    measure,
    predict,
    taper_to_zero,
    theory_cell_fields,
    wall_layer_from_datasets,
    wall_layer_of_store,
)

__all__ = ["BOUNDARIES", "GASES", "LAYERS", "WALL_LAYER", "FieldVelocity", "PhoresisMeasurement",
           "PhoresisPrediction", "cell_geometry", "cell_potential", "creep_from_profiles",
           "elastic_gas", "is_equilibrium", "legendre_profiles",
           "md_cell_fields", "measure", "predict", "taper_to_zero", "theory_cell_fields", "WallLayerMeasurement",
           "wall_layer_from_datasets", "wall_layer_of_store"]

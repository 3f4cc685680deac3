"""Self-phoresis measured in MD and predicted for MD's box: a held spherical intruder that
sources W in a 3D periodic box of the driven gas (the method, the estimators and what is
measured are in `measure`'s docstring).

Modules: intruder (the tapered W, its cells, the system's geometry, the gases), predict (the
theory for MD's box), measure (the MD of the held intruder and its estimators), fields (the
fields around the intruder on the MD cells, MD and theory through one estimator), wall_layer
(the gas layer at the wall measured by the engine: stresses, heat flux, the force balance).
"""

from __future__ import annotations

from .fields import (
    LAYERS,
    WALL_LAYER,
    CellGeometry,
    FieldVelocity,
    cell_geometry,
    field_velocity,
    legendre_profiles,
    md_cell_fields,
    theory_cell_fields,
)
from .intruder import (
    GASES,
    cell_potential,
    elastic_gas,
    is_equilibrium,
    taper_to_zero,
)
from .measure import (
    PhoresisMeasurement,
    creep_from_profiles,
    default_wall_layer,
    measure,
)
from .predict import (
    PhoresisPrediction,
    predict,
)
from .wall_layer import (
    WallLayerMeasurement,
    heat_flux_sign,
    wall_layer_from_datasets,
    wall_layer_of_store,
)

__all__ = ["CellGeometry", "FieldVelocity", "GASES", "LAYERS", "PhoresisMeasurement", "PhoresisPrediction",
           "WALL_LAYER", "WallLayerMeasurement", "cell_geometry", "cell_potential", "creep_from_profiles",
           "default_wall_layer", "elastic_gas", "field_velocity", "heat_flux_sign", "is_equilibrium",
           "legendre_profiles", "md_cell_fields", "measure", "predict", "taper_to_zero", "theory_cell_fields",
           "wall_layer_from_datasets", "wall_layer_of_store"]

"""The flow estimators, applied alike to MD realisations and to theory fields.

    flow        `flow_estimates`: the one flow estimator (u_kin, modes, projections, ranges;
                the weight an argument), reflection symmetrisation, coarse blocks
    blocks      errors from the blocks inside each realisation, their autocorrelation time
    response    the gas's linear response to the two-mode W (g_kx - g_ky, xi, gamma)
    statistics  the noise-corrected kinetic sum and the jackknife every estimator uses

The fields come from `md.fields.CellFields` (MD realisations, or a theory as one noise-free
realisation), the one reader of the MD integrals.
"""

from ..md.fields import CellFields, theory_energy_density
from ..potentials import two_mode_shape
from .blocks import autocorrelation_time, block_mode_amplitude
from .flow import WEIGHTS, coarse_blocks, default_block, ensemble_fields, flow_estimates, reflection_symmetrize
from .response import response_coefficients
from .statistics import FEW_SAMPLES, JACKKNIFE_MIN, jackknife, kinetic_sums

__all__ = ["FEW_SAMPLES", "JACKKNIFE_MIN", "WEIGHTS", "CellFields", "autocorrelation_time", "block_mode_amplitude",
           "coarse_blocks", "default_block", "ensemble_fields", "flow_estimates", "jackknife", "kinetic_sums",
           "reflection_symmetrize", "response_coefficients", "theory_energy_density", "two_mode_shape"]

"""The hydrodynamic solver's failure: it carries the last good state."""

from __future__ import annotations

import xarray as xr

from ..errors import GrainflowError


class SolverError(GrainflowError, RuntimeError):
    """No steady state was reached. `.result` holds the last good state (an xarray
    Dataset, with the residual history) so nothing is lost."""

    def __init__(self, message: str, result: xr.Dataset | None = None):
        super().__init__(message)
        self.result = result

"""Exceptions and warnings raised by grainflow.

Every error about user input is a `GrainflowInputError` (a `ValueError`)
whose message names the offending argument, so that a bad call fails at the
boundary with a readable sentence instead of deep inside numpy.
"""


class GrainflowInputError(ValueError):
    """An argument has a value grainflow cannot work with."""


class GrainflowWarning(UserWarning):
    """Base class of grainflow's warnings."""


class ResolutionWarning(GrainflowWarning):
    """A grid is too coarse to resolve the field given on it."""

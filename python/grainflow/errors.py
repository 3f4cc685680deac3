"""Exceptions and warnings raised by grainflow: one hierarchy.

    GrainflowError                      everything grainflow raises on purpose
    +-- GrainflowInputError (ValueError)  an argument or a file has a value grainflow
    |   |                                 cannot work with; the message names it
    |   +-- EngineParameterError          the MD engine refused a parameter (.parameter)
    |   +-- OverlapError                  given disk positions overlap
    |   +-- TooDenseError                 random insertion could not place every disk
    |   +-- CheckpointError               a checkpoint cannot be used (.path):
    |       +-- TruncatedCheckpointError    it ends before its data
    |       +-- ForeignCheckpointError      it is not a grainflow MD checkpoint
    |       +-- CheckpointVersionError      another format version
    |       +-- CheckpointDimensionError    a 2D file for a 3D run or the other way
    |       +-- CorruptCheckpointError      its contents contradict each other (or its checksum)
    +-- SimulationError                   a run could not go on
    |   +-- InelasticCollapseError        the event rate diverged (a collapsing cluster)
    +-- QuadratureError                   the phoresis theory's radial quadrature does not
                                          resolve W to the tolerance asked (.error)

    GrainflowWarning (UserWarning)
    +-- ResolutionWarning                 a grid is too coarse for the field given on it
    +-- TruncationWarning                 a spherical-harmonic truncation misses more than
                                          the tolerance asked

so that a caller can tell bad input from a damaged file. `hydro.SolverError` is a
`GrainflowError` as well.
"""

from __future__ import annotations


class GrainflowError(Exception):
    """Base class of every error grainflow raises on purpose."""


class GrainflowInputError(GrainflowError, ValueError):
    """An argument has a value grainflow cannot work with."""


class EngineParameterError(GrainflowInputError):
    """The MD engine refused a parameter; `.parameter` names it."""

    def __init__(self, message: str, parameter: str | None = None):
        super().__init__(message)
        self.parameter = parameter


class OverlapError(GrainflowInputError):
    """Two disks of the given positions overlap."""


class TooDenseError(GrainflowInputError):
    """Random sequential insertion could not place every disk."""


class CheckpointError(GrainflowInputError):
    """A checkpoint file cannot be used; `.path` is the file (when known)."""

    def __init__(self, message: str, path: str | None = None):
        super().__init__(message)
        self.path = path


class TruncatedCheckpointError(CheckpointError):
    """The checkpoint ends before its data does (an interrupted copy, a full disk)."""


class ForeignCheckpointError(CheckpointError):
    """The file is not a grainflow MD checkpoint."""


class CheckpointVersionError(CheckpointError):
    """The checkpoint was written in another format version."""


class CheckpointDimensionError(CheckpointError):
    """A checkpoint of a simulation in another dimension than the one asked for."""


class CorruptCheckpointError(CheckpointError):
    """The checkpoint's contents contradict each other."""


class SimulationError(GrainflowError):
    """A simulation could not go on (the input was valid, the dynamics was not)."""


class InelasticCollapseError(SimulationError):
    """The MD event rate diverged: a cluster of particles collapsing inelastically."""


#: the engine's error kinds (`_core.EngineError.args[0]`: grainflow_md's `EngineError::code`)
_ENGINE_KINDS: dict[str, type[GrainflowError]] = {
    "grid": GrainflowInputError,  # the box lengths, cell size or cell values make no cell grid
    "inelastic_collapse": InelasticCollapseError,
    "bad_parameter": EngineParameterError,
    "overlap": OverlapError,
    "too_dense": TooDenseError,
    "checkpoint_truncated": TruncatedCheckpointError,
    "checkpoint_foreign": ForeignCheckpointError,
    "checkpoint_version": CheckpointVersionError,
    "checkpoint_dimension": CheckpointDimensionError,
    "checkpoint_corrupt": CorruptCheckpointError,
}


def engine_error(exc: Exception, *, path: str | None = None) -> GrainflowError:
    """grainflow's exception for an error of the Rust engine (`_core.EngineError`, whose
    args are (kind, message, parameter)); `path` prefixes checkpoint messages."""
    args = getattr(exc, "args", ())
    kind, message, parameter = (tuple(args) + (None, None, None))[:3] if len(args) >= 2 else (None, str(exc), None)
    cls = _ENGINE_KINDS.get(kind, GrainflowInputError) if isinstance(kind, str) else GrainflowInputError
    if issubclass(cls, CheckpointError):
        return cls(f"checkpoint {path!r}: {message}" if path else str(message), path)
    if issubclass(cls, EngineParameterError):
        return cls(str(message), parameter)
    return cls(str(message))


class QuadratureError(GrainflowError):
    """The radial quadrature does not resolve W to the requested tolerance (`.error`)."""

    def __init__(self, message: str, error: float):
        super().__init__(message)
        self.error = error


class GrainflowWarning(UserWarning):
    """Base class of grainflow's warnings."""


class ResolutionWarning(GrainflowWarning):
    """A grid is too coarse to resolve the field given on it."""


class TruncationWarning(GrainflowWarning):
    """The spherical-harmonic truncation misses more than the requested tolerance."""

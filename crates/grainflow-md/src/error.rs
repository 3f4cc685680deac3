//! Typed errors of the engine: what went wrong building a grid, setting a simulation up,
//! running it or reading a checkpoint, so that a caller can tell bad input from a damaged
//! file or a run that could not go on.
//!
//! Each step has its own error type (`GridError`, `SetupError`, `CheckpointError`, and
//! the inelastic collapse a run stops on); `EngineError` is any of them, the one type a
//! binding maps to its own exceptions: `kind()` says which step failed, `code()` the
//! stable fine-grained name, `parameter()` the parameter at fault when there is one.

use crate::grid::GridError;
use crate::sim::COLLAPSE_RATE;

/// Why a simulation could not be set up.
#[derive(Debug, Clone, PartialEq)]
pub enum SetupError {
    /// A parameter has a value the engine cannot use; `name` is the parameter.
    BadParameter { name: &'static str, message: String },
    /// Two disks of the given positions overlap.
    Overlap { i: usize, j: usize },
    /// Random sequential insertion could not place every disk.
    TooDense { placed: usize, requested: usize },
}

impl SetupError {
    pub(crate) fn bad(name: &'static str, message: impl Into<String>) -> Self {
        SetupError::BadParameter {
            name,
            message: message.into(),
        }
    }

    /// A stable name of the variant, for bindings that map it to their own error types.
    pub fn code(&self) -> &'static str {
        match self {
            SetupError::BadParameter { .. } => "bad_parameter",
            SetupError::Overlap { .. } => "overlap",
            SetupError::TooDense { .. } => "too_dense",
        }
    }
}

impl std::fmt::Display for SetupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SetupError::BadParameter { message, .. } => write!(f, "{message}"),
            SetupError::Overlap { i, j } => write!(f, "disks {i} and {j} overlap in the given positions"),
            SetupError::TooDense { placed, requested } => write!(
                f,
                "random insertion placed only {placed} of {requested} disks: the density is too high \
                 for random sequential insertion; give positions explicitly"
            ),
        }
    }
}

impl std::error::Error for SetupError {}

/// Why a checkpoint could not be restored.
#[derive(Debug, Clone, PartialEq)]
pub enum CheckpointError {
    /// A checkpoint ends before its data does.
    Truncated,
    /// Bytes that are not a grainflow engine checkpoint (wrong magic).
    Foreign,
    /// A checkpoint of another layout version.
    Version { found: u64, expected: u64 },
    /// A checkpoint of a simulation in another dimension than the engine reading it.
    Dimension { found: usize, expected: usize },
    /// A checkpoint whose contents contradict each other.
    Corrupt(String),
}

impl CheckpointError {
    /// A stable name of the variant, for bindings that map it to their own error types.
    pub fn code(&self) -> &'static str {
        match self {
            CheckpointError::Truncated => "checkpoint_truncated",
            CheckpointError::Foreign => "checkpoint_foreign",
            CheckpointError::Version { .. } => "checkpoint_version",
            CheckpointError::Dimension { .. } => "checkpoint_dimension",
            CheckpointError::Corrupt(_) => "checkpoint_corrupt",
        }
    }
}

impl std::fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CheckpointError::Truncated => write!(f, "the checkpoint is truncated"),
            CheckpointError::Foreign => write!(f, "not a grainflow MD engine checkpoint"),
            CheckpointError::Version { found, expected } => write!(
                f,
                "checkpoint format {found} is not supported by this build (format {expected})"
            ),
            CheckpointError::Dimension { found, expected } => write!(
                f,
                "the checkpoint holds a {found}D simulation, not a {expected}D one"
            ),
            CheckpointError::Corrupt(what) => write!(f, "the checkpoint is damaged: {what}"),
        }
    }
}

impl std::error::Error for CheckpointError {}

/// Any error of the engine.
#[derive(Debug, Clone, PartialEq)]
pub enum EngineError {
    /// The box and cell size do not make a cell grid, or the potential does not fit it.
    Grid(GridError),
    /// The parameters or the initial state cannot be used.
    Setup(SetupError),
    /// A run stopped on an inelastic collapse (`Simulation::collapsed`) at `time`: the
    /// event rate exceeded `COLLAPSE_RATE`.
    Collapse { time: f64 },
    /// A checkpoint cannot be restored.
    Checkpoint(CheckpointError),
}

impl EngineError {
    /// Which step failed: "grid", "setup", "collapse" or "checkpoint".
    pub fn kind(&self) -> &'static str {
        match self {
            EngineError::Grid(_) => "grid",
            EngineError::Setup(_) => "setup",
            EngineError::Collapse { .. } => "collapse",
            EngineError::Checkpoint(_) => "checkpoint",
        }
    }

    /// A stable fine-grained name: "grid"; "bad_parameter", "overlap" or "too_dense"
    /// (`SetupError::code`); "inelastic_collapse"; "checkpoint_truncated",
    /// "checkpoint_foreign", "checkpoint_version", "checkpoint_dimension" or
    /// "checkpoint_corrupt" (`CheckpointError::code`).
    pub fn code(&self) -> &'static str {
        match self {
            EngineError::Grid(_) => "grid",
            EngineError::Setup(e) => e.code(),
            EngineError::Collapse { .. } => "inelastic_collapse",
            EngineError::Checkpoint(e) => e.code(),
        }
    }

    /// The parameter at fault, when the error names one.
    pub fn parameter(&self) -> Option<&'static str> {
        match self {
            EngineError::Setup(SetupError::BadParameter { name, .. }) => Some(name),
            EngineError::Grid(
                GridError::NonPositive { name, .. } | GridError::NotDivisible { name, .. },
            ) => Some(name),
            _ => None,
        }
    }
}

impl std::fmt::Display for EngineError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EngineError::Grid(e) => e.fmt(f),
            EngineError::Setup(e) => e.fmt(f),
            EngineError::Collapse { time } => write!(
                f,
                "inelastic collapse at t = {time:.6}: more than {COLLAPSE_RATE:.0e} events per particle per \
                 unit time (particles cluster and collide without end; inject energy, raise alpha or \
                 lower the density)"
            ),
            EngineError::Checkpoint(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for EngineError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            EngineError::Grid(e) => Some(e),
            EngineError::Setup(e) => Some(e),
            EngineError::Collapse { .. } => None,
            EngineError::Checkpoint(e) => Some(e),
        }
    }
}

impl From<GridError> for EngineError {
    fn from(e: GridError) -> Self {
        EngineError::Grid(e)
    }
}

impl From<SetupError> for EngineError {
    fn from(e: SetupError) -> Self {
        EngineError::Setup(e)
    }
}

impl From<CheckpointError> for EngineError {
    fn from(e: CheckpointError) -> Self {
        EngineError::Checkpoint(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_error_has_its_kind_code_and_parameter() {
        let grid = EngineError::from(GridError::NotDivisible {
            name: "lx",
            length: 10.0,
            cell_size: 1.5,
        });
        assert_eq!(
            (grid.kind(), grid.code(), grid.parameter()),
            ("grid", "grid", Some("lx"))
        );
        let bad = EngineError::from(SetupError::bad("alpha", "alpha must lie in (0, 1], got 2"));
        assert_eq!(
            (bad.kind(), bad.code(), bad.parameter()),
            ("setup", "bad_parameter", Some("alpha"))
        );
        assert_eq!(bad.to_string(), "alpha must lie in (0, 1], got 2");
        let collapse = EngineError::Collapse { time: 12.5 };
        assert_eq!(
            (collapse.kind(), collapse.code(), collapse.parameter()),
            ("collapse", "inelastic_collapse", None)
        );
        assert!(collapse
            .to_string()
            .starts_with("inelastic collapse at t = 12.500000: more than 1e6 events"));
        let ckpt = EngineError::from(CheckpointError::Corrupt("x".into()));
        assert_eq!(
            (ckpt.kind(), ckpt.code()),
            ("checkpoint", "checkpoint_corrupt")
        );
        assert_eq!(ckpt.to_string(), "the checkpoint is damaged: x");
    }
}

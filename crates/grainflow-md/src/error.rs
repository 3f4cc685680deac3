//! Typed errors of the engine: what went wrong setting a simulation up or reading a
//! checkpoint, so that a caller can tell bad input from a damaged file.

/// Why a simulation could not be set up.
#[derive(Debug, Clone, PartialEq)]
pub enum SetupError {
    BadParameter(String),
    Overlap { i: usize, j: usize },
    TooDense { placed: usize, requested: usize },
}

impl std::fmt::Display for SetupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SetupError::BadParameter(s) => write!(f, "{s}"),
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

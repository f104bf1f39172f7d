//! The one error type of the core.

use thiserror::Error;

/// Everything that can go wrong on input a user can feed in.
///
/// The `Display` form starts with a machine-readable kind (`invalid_mesh`, `mismatch`,
/// `invalid_option`) followed by `": "` and a message naming the problem; the Python
/// bindings map the kind to a typed exception in one place.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// A mesh is empty, holds non-finite values, or has bad faces.
    #[error("invalid_mesh: {0}")]
    InvalidMesh(String),
    /// Two meshes that must share topology do not.
    #[error("mismatch: {0}")]
    Mismatch(String),
    /// An option is out of range.
    #[error("invalid_option: {0}")]
    InvalidOption(String),
}

impl Error {
    /// The same error with `pose <k>: ` before its message (batches name the bad pose).
    pub fn in_pose(self, k: usize) -> Error {
        match self {
            Error::InvalidMesh(m) => Error::InvalidMesh(format!("pose {k}: {m}")),
            Error::Mismatch(m) => Error::Mismatch(format!("pose {k}: {m}")),
            Error::InvalidOption(m) => Error::InvalidOption(format!("pose {k}: {m}")),
        }
    }
}

/// Result alias used across the core.
pub type Result<T> = std::result::Result<T, Error>;

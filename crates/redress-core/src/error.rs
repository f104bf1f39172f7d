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

/// Result alias used across the core.
pub type Result<T> = std::result::Result<T, Error>;

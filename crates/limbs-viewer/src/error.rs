//! Errors of the viewers.

use thiserror::Error;

/// Everything that can go wrong while building a replay or rendering an episode.
#[derive(Debug, Error)]
pub enum ViewerError {
    /// An option is outside its valid range.
    #[error("invalid `{field}` = {value}: {expected}")]
    InvalidOption {
        /// Name of the option (as on the command line).
        field: &'static str,
        /// The value given.
        value: String,
        /// The valid range.
        expected: String,
    },
    /// The recording has no frames or inconsistent limb counts.
    #[error("malformed recording: {0}")]
    Recording(String),
    /// Reading or writing a file failed.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// What failed.
        message: String,
    },
    /// Image or video encoding failed.
    #[error("encoding {format}: {message}")]
    Encode {
        /// `gif`, `png` or `mp4`.
        format: &'static str,
        /// What the encoder said.
        message: String,
    },
}

/// Result of the viewer functions.
pub type ViewerResult<T> = Result<T, ViewerError>;

/// Wraps an I/O error with the path it concerned.
pub(crate) fn io_err(path: &str, e: impl std::fmt::Display) -> ViewerError {
    ViewerError::Io {
        path: path.to_string(),
        message: e.to_string(),
    }
}

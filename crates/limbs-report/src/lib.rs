//! # limbs-report
//!
//! What the experiments say, as files: the paper's evaluation protocol and every figure.
//!
//! * [`suite`] — Tables 1 and 2 (their layouts as data), every (model, scenario) pair
//!   evaluated, aggregated over seeds and written as Markdown, CSV and JSON; the zero-shot
//!   limb sweep and the morphology at test.
//! * [`training_curves`] — Figure 4: the evaluation curves of a models tree, by method.
//! * [`appendix`] — the morphology over training and the monolithic score against chain
//!   length.
//! * [`run_curves`] — one run's `curves.{png,svg}`.
//! * [`figures`] — the drawing shared by all of them (panels, colours, the bundled font).
//!
//! Models trees are laid out `<task>/<method>/seed<k>/` with method names from
//! [`limbs_policy::Method`].

pub mod appendix;
pub mod figures;
pub mod run_curves;
pub mod suite;
pub mod training_curves;

use thiserror::Error;

/// Errors of reporting.
#[derive(Debug, Error)]
pub enum ReportError {
    /// A file could not be read or written.
    #[error("I/O error on `{path}`: {message}")]
    Io {
        /// The path.
        path: String,
        /// The OS message.
        message: String,
    },
    /// A figure could not be drawn (the plotting backend's message).
    #[error("cannot draw a figure: {0}")]
    Plot(String),
    /// An option is outside its valid range.
    #[error("invalid option: `{field}` = {value}; expected {expected}")]
    InvalidOption {
        /// The option.
        field: String,
        /// Given value.
        value: String,
        /// Valid range.
        expected: String,
    },
    /// A models tree holds nothing to report on, or something that does not belong.
    #[error("models tree `{root}`: {message}")]
    Models {
        /// The tree's root.
        root: String,
        /// What is wrong.
        message: String,
    },
    /// A model could not be loaded or evaluated.
    #[error("{context}: {source}")]
    Model {
        /// Which model, on which scenario.
        context: String,
        /// The cause.
        #[source]
        source: limbs_train::TrainError,
    },
    /// Training-side failure (metrics, checkpoints).
    #[error(transparent)]
    Train(#[from] limbs_train::TrainError),
    /// The arena rejected something.
    #[error(transparent)]
    Sim(#[from] limbs_sim::SimError),
}

/// Wraps an I/O error with its path.
pub(crate) fn io_err(path: impl AsRef<std::path::Path>, e: impl std::fmt::Display) -> ReportError {
    ReportError::Io {
        path: path.as_ref().display().to_string(),
        message: e.to_string(),
    }
}

/// Wraps a drawing error.
pub(crate) fn plot_err(e: impl std::fmt::Display) -> ReportError {
    ReportError::Plot(e.to_string())
}

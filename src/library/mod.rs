//! The pre-motion library (paper, section III-E): many jumps planned offline from a spec
//! ([`spec`]), stored as trajectory files with a YAML index sorted by energy ([`index`], built by
//! [`build`](mod@build)), and the selector that picks the entry to play for a request at run time
//! ([`select`]), and the library at run time: loaded for play, chosen from and planned between
//! off the control tick ([`runtime`]). Format: `docs/library-format.md`.
pub mod build;
pub mod index;
pub mod runtime;
pub mod select;
pub mod spec;

pub use build::{build, BuildReport, Outcome, Progress};
pub use index::{Entry, Failure, Index, Library};
pub use select::Query;
pub use spec::{LibrarySpec, LibraryTask, LoadedSpec};

use std::path::PathBuf;

/// Building, loading or reading a library failed. Every variant names the file and, where it
/// applies, the field.
#[derive(Debug, thiserror::Error)]
pub enum LibraryError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Yaml(#[from] crate::yaml::YamlError),
    #[error("{path}: field `{field}`: {reason}")]
    Spec {
        path: PathBuf,
        field: String,
        reason: String,
    },
    #[error("{path}: field `{field}`: {reason}")]
    Index {
        path: PathBuf,
        field: String,
        reason: String,
    },
    #[error("{path}: no library here (expected a directory holding index.yaml)")]
    NotFound { path: PathBuf },
    #[error(transparent)]
    Trajectory(#[from] crate::trajectory::TrajectoryError),
    #[error("thread pool: {0}")]
    ThreadPool(String),
}

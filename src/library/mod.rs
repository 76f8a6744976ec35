//! The pre-motion library (paper, section III-E): many jumps planned offline from a spec
//! ([`spec`]), stored as trajectory files with a YAML index sorted by energy ([`index`]), the
//! selector that picks the entry to play for a request ([`select`]), and the library at run time:
//! loaded for play, chosen from and planned between off the control tick ([`runtime`]). The build,
//! which proves every entry in the closed loop, is `jump-library build`
//! (`library_builder/src/build.rs`: it needs the simulator, which this crate does not depend on).
//! Format: `docs/library-format.md`.
pub mod index;
pub mod runtime;
pub mod select;
pub mod spec;

pub use index::{Entry, Failure, Index, Library, NotLanded, Shard};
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

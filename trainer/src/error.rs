//! The trainer library's errors. Each names the file (when there is one), the field, what was
//! expected and what was found.

use std::path::PathBuf;

use thiserror::Error;

/// Errors of data loading, dataset files and the pipeline stages.
#[derive(Debug, Error)]
pub enum DataError {
    /// A file or directory could not be read or written.
    #[error("{file}: {source}")]
    Io {
        /// The path.
        file: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A file's contents break its format.
    #[error("{file}: {field}: expected {expected}, found {found}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// The part of the file (a header field, a tensor name, a record number).
        field: String,
        /// What the format requires.
        expected: String,
        /// What the file holds.
        found: String,
    },
    /// A required file is missing from a directory.
    #[error("{dir}: no {what} (looked for {candidates})")]
    Missing {
        /// The directory.
        dir: PathBuf,
        /// What is missing.
        what: String,
        /// The file names tried.
        candidates: String,
    },
    /// A parameter of a pipeline stage is out of range.
    #[error("{what}: expected {expected}, found {found}")]
    Parameter {
        /// The parameter.
        what: String,
        /// The accepted values.
        expected: String,
        /// The value given.
        found: String,
    },
    /// An external command (npm) failed.
    #[error("`{command}` failed: {detail}")]
    Command {
        /// The command line.
        command: String,
        /// Its error output or status.
        detail: String,
    },
}

impl DataError {
    pub(crate) fn io(file: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let file = file.into();
        move |source| Self::Io { file, source }
    }

    pub(crate) fn invalid(
        file: impl Into<PathBuf>,
        field: impl Into<String>,
        expected: impl Into<String>,
        found: impl std::fmt::Display,
    ) -> Self {
        Self::Invalid {
            file: file.into(),
            field: field.into(),
            expected: expected.into(),
            found: found.to_string(),
        }
    }

    pub(crate) fn parameter(
        what: impl Into<String>,
        expected: impl Into<String>,
        found: impl std::fmt::Display,
    ) -> Self {
        Self::Parameter {
            what: what.into(),
            expected: expected.into(),
            found: found.to_string(),
        }
    }
}

//! Typed errors: each names the file (when there is one), the field, what was expected and what
//! was found, so a bad dataset, a bad setting and a diverged run are told apart by a caller.

use std::path::PathBuf;

use thiserror::Error;

/// What can go wrong while reading data, configuring a model or training it.
#[derive(Debug, Error)]
pub enum LearnError {
    /// A file or directory could not be read or written.
    #[error("{file}: {source}")]
    Io {
        /// The path.
        file: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A file's contents break its format (a dataset, a checkpoint, a model file).
    #[error("{file}: {field}: expected {expected}, found {found}")]
    Invalid {
        /// The file (as given; `<memory>` style names for bytes that came without one).
        file: PathBuf,
        /// The part of the file (a header field, a tensor name, a record number).
        field: String,
        /// What the format requires.
        expected: String,
        /// What the file holds.
        found: String,
    },
    /// A setting of a model, a training run or a pipeline stage is out of range.
    #[error("{what}: expected {expected}, found {found}")]
    Config {
        /// The setting.
        what: String,
        /// The accepted values.
        expected: String,
        /// The value given.
        found: String,
    },
    /// States or parameters passed to a model do not fit it.
    #[error("{what}: expected {expected}, found {found}")]
    Input {
        /// Which argument.
        what: String,
        /// What the model needs.
        expected: String,
        /// What was passed.
        found: String,
    },
    /// The training loss stopped being a finite number.
    #[error(
        "training loss at epoch {epoch}, batch {batch}: expected a finite number (lower the \
         learning rate?){note}, found {loss}"
    )]
    Diverged {
        /// The epoch, from 1.
        epoch: usize,
        /// The batch within it, from 1.
        batch: usize,
        /// The loss.
        loss: f64,
        /// What was kept (a checkpoint), as a clause starting with "; ", or empty.
        note: String,
    },
}

impl LearnError {
    /// A closure turning an I/O error on `file` into [`LearnError::Io`].
    pub fn io(file: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let file = file.into();
        move |source| Self::Io { file, source }
    }

    /// [`LearnError::Invalid`].
    pub fn invalid(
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

    /// [`LearnError::Config`].
    pub fn config(
        what: impl Into<String>,
        expected: impl Into<String>,
        found: impl std::fmt::Display,
    ) -> Self {
        Self::Config {
            what: what.into(),
            expected: expected.into(),
            found: found.to_string(),
        }
    }

    /// [`LearnError::Input`].
    pub fn input(
        what: impl Into<String>,
        expected: impl Into<String>,
        found: impl std::fmt::Display,
    ) -> Self {
        Self::Input {
            what: what.into(),
            expected: expected.into(),
            found: found.to_string(),
        }
    }
}

//! Typed errors: every message names where the problem is, what was expected and what was found.

use thiserror::Error;

/// A tree file that cannot be used. Produced before anything is allocated from its contents.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FormatError {
    /// The text is longer than [`crate::format::MAX_FILE_BYTES`].
    #[error("the tree file is {found} bytes; at most {limit} bytes are accepted")]
    TooLarge {
        /// Size of the text in bytes.
        found: usize,
        /// The limit in bytes.
        limit: usize,
    },
    /// Not JSON at all, or JSON whose structure does not match the schema.
    #[error("at `{path}`: {message}")]
    Schema {
        /// JSON path of the offending value (`.` for the document itself).
        path: String,
        /// What serde reported, with line and column.
        message: String,
    },
    /// Well-formed JSON whose values break a rule of the format.
    #[error("at `{path}`: expected {expected}, found {found}")]
    Invalid {
        /// JSON path of the offending value, e.g. `nodes[2].weights`.
        path: String,
        /// What the format requires there.
        expected: String,
        /// What the file holds there.
        found: String,
    },
}

impl FormatError {
    pub(crate) fn invalid(
        path: impl Into<String>,
        expected: impl Into<String>,
        found: impl std::fmt::Display,
    ) -> Self {
        Self::Invalid {
            path: path.into(),
            expected: expected.into(),
            found: found.to_string(),
        }
    }
}

/// Inputs passed to inference or explanation calls that do not fit the tree.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum InputError {
    /// An array has the wrong shape.
    #[error("{what}: expected shape {expected:?}, found {found:?}")]
    Shape {
        /// Which argument.
        what: &'static str,
        /// The shape the tree needs (`0` stands for "any length").
        expected: Vec<usize>,
        /// The shape that was passed.
        found: Vec<usize>,
    },
    /// A value is outside what the call accepts (a node index, a feature index, a grid size...).
    #[error("{what}: expected {expected}, found {found}")]
    OutOfRange {
        /// Which argument.
        what: &'static str,
        /// The accepted values.
        expected: String,
        /// The value that was passed.
        found: String,
    },
    /// The call needs an image input (pixel heatmaps) but the tree reads a feature vector.
    #[error("{what} needs a tree over image inputs; this tree reads a feature vector")]
    NotAnImage {
        /// Which call.
        what: &'static str,
    },
}

/// Reading or writing a tree file on disk (native only).
#[cfg(not(target_arch = "wasm32"))]
#[derive(Debug, Error)]
pub enum TreeFileError {
    /// The file could not be read or written.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: std::path::PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The file was read but is not a valid tree.
    #[error("{file}: {source}")]
    Format {
        /// The file.
        file: std::path::PathBuf,
        /// What is wrong with it.
        #[source]
        source: FormatError,
    },
}

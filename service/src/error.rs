//! The service's errors, each with the HTTP status it answers with and a message that says what
//! was wrong and what was expected.

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use ddt_learn::error::LearnError;

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// No token, or one the service does not know (401).
    #[error("{0}")]
    Unauthorized(String),
    /// A known token asking for something it may not do (403).
    #[error("{0}")]
    Forbidden(String),
    /// No such pool, invite or pair (404).
    #[error("{0}")]
    NotFound(String),
    /// A request that breaks the API's rules: its field, what was expected, what came (400).
    #[error("{field}: expected {expected}, found {found}")]
    BadRequest {
        /// The part of the request.
        field: String,
        /// What the API accepts.
        expected: String,
        /// What was sent.
        found: String,
    },
    /// Something that clashes with what is stored (409).
    #[error("{0}")]
    Conflict(String),
    /// A body over the limit (413).
    #[error("the request body is over the limit of {limit} bytes")]
    TooLarge {
        /// The limit.
        limit: usize,
    },
    /// A pool upload that is not a valid dataset file (422, the dataset reader's message).
    #[error("{0}")]
    InvalidDataset(#[from] LearnError),
    /// The database failed a query or a commit: nothing of the request was acknowledged (503).
    #[error("not stored: the database failed: {0}")]
    Database(#[from] sqlx::Error),
    /// A batch of writes the database refused (a full disk, a read-only file): none of them
    /// acknowledged, the client keeps its answers (503).
    #[error("not stored: the database failed: {0}")]
    NotStored(String),
    /// The database could not be opened.
    #[error("cannot open the database {db}: {message}")]
    Open {
        /// The file or URL (without a password).
        db: String,
        /// The driver's message.
        message: String,
    },
    /// A stored value this build cannot read.
    #[error("the database holds {found} in {what}, which this build cannot read")]
    Corrupt {
        /// The column.
        what: String,
        /// The value.
        found: String,
    },
    /// A setting of the service out of range.
    #[error("{what}: expected {expected}, found {found}")]
    Config {
        /// The setting.
        what: String,
        /// The accepted values.
        expected: String,
        /// The value given.
        found: String,
    },
    /// A file could not be read or written.
    #[error("{file}: {source}")]
    Io {
        /// The path.
        file: std::path::PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The service is shutting down or its writer stopped (503).
    #[error("the service is not taking writes: {0}")]
    Stopped(String),

    /// A call to a service ([`crate::client`]) failed: no answer, or an error status.
    #[error("the label service at {url}: {message}")]
    Remote {
        /// The endpoint called.
        url: String,
        /// Its status and message, or why there was no answer.
        message: String,
    },
}

impl ServiceError {
    /// A request field's error.
    pub fn bad(
        field: impl Into<String>,
        expected: impl Into<String>,
        found: impl ToString,
    ) -> Self {
        Self::BadRequest {
            field: field.into(),
            expected: expected.into(),
            found: found.to_string(),
        }
    }

    /// The HTTP status the API answers with.
    pub fn status(&self) -> StatusCode {
        match self {
            Self::Unauthorized(_) => StatusCode::UNAUTHORIZED,
            Self::Forbidden(_) => StatusCode::FORBIDDEN,
            Self::NotFound(_) => StatusCode::NOT_FOUND,
            Self::BadRequest { .. } | Self::Config { .. } => StatusCode::BAD_REQUEST,
            Self::Conflict(_) => StatusCode::CONFLICT,
            Self::TooLarge { .. } => StatusCode::PAYLOAD_TOO_LARGE,
            Self::InvalidDataset(_) => StatusCode::UNPROCESSABLE_ENTITY,
            Self::Database(_) | Self::NotStored(_) | Self::Stopped(_) | Self::Open { .. } => {
                StatusCode::SERVICE_UNAVAILABLE
            }
            Self::Corrupt { .. } | Self::Io { .. } => StatusCode::INTERNAL_SERVER_ERROR,
            Self::Remote { .. } => StatusCode::BAD_GATEWAY,
        }
    }
}

impl IntoResponse for ServiceError {
    fn into_response(self) -> Response {
        let body = serde_json::json!({ "error": self.to_string() });
        (self.status(), axum::Json(body)).into_response()
    }
}

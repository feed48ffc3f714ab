//! Request bodies read with a limit and JSON read strictly (unknown fields refused), each
//! failure a [`ServiceError`] that names the limit or the field.

use axum::body::Bytes;
use axum::extract::{FromRequest, Request};
use serde::de::DeserializeOwned;

use crate::error::ServiceError;

/// The most a JSON body may hold.
pub const JSON_LIMIT: usize = 16 * 1024;

/// Reads `req`'s body, refusing one over `limit` bytes.
pub async fn read_body(req: Request, limit: usize) -> Result<Bytes, ServiceError> {
    axum::body::to_bytes(req.into_body(), limit)
        .await
        .map_err(|_| ServiceError::TooLarge { limit })
}

/// A JSON body of at most [`JSON_LIMIT`] bytes, deserialised strictly.
#[derive(Debug)]
pub struct StrictJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for StrictJson<T> {
    type Rejection = ServiceError;

    async fn from_request(req: Request, _: &S) -> Result<Self, Self::Rejection> {
        let bytes = read_body(req, JSON_LIMIT).await?;
        parse_json(&bytes).map(StrictJson)
    }
}

/// `bytes` as a `T`, with the failing field in the message.
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, ServiceError> {
    let de = &mut serde_json::Deserializer::from_slice(bytes);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let field = if path == "." {
            "body".to_string()
        } else {
            format!("body.{path}")
        };
        ServiceError::bad(
            field,
            "this endpoint's JSON (the README's API table)",
            e.inner(),
        )
    })
}

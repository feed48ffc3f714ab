//! The HTTP API (axum): the routes, who may call each, and the cross-origin rule. The README's
//! API table lists them.

mod admin;
mod annotate;
pub mod body;

use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, HeaderValue, Method};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{delete, get, post};
use axum::Router;
use tower_http::cors::{AllowOrigin, CorsLayer};
use tower_http::services::{ServeDir, ServeFile};

use crate::error::ServiceError;
use crate::service::Service;

/// What every handler sees.
#[derive(Debug, Clone)]
pub struct AppState {
    /// The service.
    pub service: Arc<Service>,
    /// The most a pool upload may hold, bytes.
    pub max_pool_bytes: usize,
}

/// The bearer token of a request.
pub(crate) fn token(headers: &HeaderMap) -> Result<&str, ServiceError> {
    crate::auth::bearer(
        headers
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok()),
    )
}

/// The API, the explorer's files from `www` (when given) and the origin rule.
pub fn router(state: AppState, www: Option<&std::path::Path>, allow_origins: &[String]) -> Router {
    let api = Router::new()
        .route("/admin", get(admin::page))
        .route("/api/health", get(admin::health))
        .route(
            "/api/pools",
            post(admin::create_pool).get(admin::list_pools),
        )
        .route("/api/pools/{id}/invites", post(admin::invite))
        .route("/api/pools/{id}/pairs", post(admin::add_pairs))
        .route("/api/invites/{id}", delete(admin::revoke))
        .route("/api/pools/{id}/stats", get(admin::stats))
        .route("/api/pools/{id}/export", get(admin::export))
        .route("/api/pools/{id}/tree", get(admin::tree))
        .route("/api/join", post(annotate::join))
        .route("/api/next", get(annotate::next))
        .route("/api/pairs", get(annotate::pairs))
        .route("/api/answers", post(annotate::answer))
        .route("/api/{*rest}", axum::routing::any(not_found))
        .with_state(state);
    let app = match www {
        Some(dir) => api
            .fallback_service(ServeDir::new(dir).fallback(ServeFile::new(dir.join("index.html")))),
        None => api,
    };
    let allowed: Arc<Vec<String>> = Arc::new(allow_origins.to_vec());
    let cors = CorsLayer::new()
        .allow_origin(AllowOrigin::list(
            allow_origins
                .iter()
                .filter_map(|o| HeaderValue::from_str(o).ok()),
        ))
        .allow_methods([Method::GET, Method::POST, Method::DELETE])
        .allow_headers([header::AUTHORIZATION, header::CONTENT_TYPE]);
    app.layer(middleware::from_fn_with_state(
        allowed,
        same_origin_or_allowed,
    ))
    .layer(cors)
}

async fn not_found(req: Request) -> ServiceError {
    ServiceError::NotFound(format!(
        "no API route {} {}",
        req.method(),
        req.uri().path()
    ))
}

/// Refuses a request whose `Origin` is neither this service nor one `--allow-origin` names,
/// before it reaches a handler (CORS headers alone would let a simple POST through).
async fn same_origin_or_allowed(
    State(allowed): State<Arc<Vec<String>>>,
    req: Request,
    next: Next,
) -> Response {
    let origin = req
        .headers()
        .get(header::ORIGIN)
        .and_then(|v| v.to_str().ok());
    if let Some(origin) = origin {
        let host = req
            .headers()
            .get(header::HOST)
            .and_then(|v| v.to_str().ok())
            .unwrap_or("");
        let own = origin
            .strip_prefix("http://")
            .or_else(|| origin.strip_prefix("https://"));
        if own != Some(host) && !allowed.iter().any(|a| a == origin) {
            return ServiceError::Forbidden(format!(
                "cross-origin request from {origin} refused: start the service with \
                 --allow-origin {origin} to allow it"
            ))
            .into_response();
        }
    }
    next.run(req).await
}

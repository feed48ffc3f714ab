//! The admin's routes: pools, invites, results, export.

use axum::extract::rejection::{PathRejection, QueryRejection};
use axum::extract::{Path, Query, Request, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;

use crate::api::body::{read_body, StrictJson};
use crate::api::{token, AppState};
use crate::error::ServiceError;
use crate::service::{ExportLabels, PoolParams};

pub(crate) fn path_id(p: Result<Path<i64>, PathRejection>) -> Result<i64, ServiceError> {
    p.map(|Path(id)| id)
        .map_err(|e| ServiceError::bad("path id", "a whole number", e.body_text()))
}

pub(crate) fn query<T>(q: Result<Query<T>, QueryRejection>) -> Result<T, ServiceError> {
    q.map(|Query(v)| v)
        .map_err(|e| ServiceError::bad("query string", "this endpoint's parameters", e.body_text()))
}

/// `GET /admin`: the admin's page (it asks for the token and reads the stats every 2 s).
pub(crate) async fn page() -> Response {
    axum::response::Html(include_str!("admin.html")).into_response()
}

/// `GET /api/health`.
pub(crate) async fn health(State(s): State<AppState>) -> Response {
    Json(serde_json::json!({ "ok": true, "database": s.service.store.backend.name() }))
        .into_response()
}

/// `POST /api/pools?name=..` with a dataset file as the body.
pub(crate) async fn create_pool(
    State(s): State<AppState>,
    q: Result<Query<PoolParams>, QueryRejection>,
    req: Request,
) -> Result<Response, ServiceError> {
    s.service.check_admin(token(req.headers())?)?;
    let params = query(q)?;
    let file = read_body(req, s.max_pool_bytes).await?;
    let pool = s.service.create_pool(&params, file.to_vec()).await?;
    Ok((StatusCode::CREATED, Json(pool)).into_response())
}

/// `POST /api/pools/{id}/pairs` with a dataset file as the body: the pool grows by its pairs
/// (201; 200 when a batch of that file is there already).
pub(crate) async fn add_pairs(
    State(s): State<AppState>,
    id: Result<Path<i64>, PathRejection>,
    req: Request,
) -> Result<Response, ServiceError> {
    s.service.check_admin(token(req.headers())?)?;
    let id = path_id(id)?;
    let file = read_body(req, s.max_pool_bytes).await?;
    let batch = s.service.add_pairs(id, &file, s.max_pool_bytes).await?;
    let status = if batch.added {
        StatusCode::CREATED
    } else {
        StatusCode::OK
    };
    Ok((status, Json(batch)).into_response())
}

/// `GET /api/pools`.
pub(crate) async fn list_pools(
    State(s): State<AppState>,
    headers: HeaderMap,
) -> Result<Response, ServiceError> {
    s.service.check_admin(token(&headers)?)?;
    Ok(Json(s.service.pools()).into_response())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct InviteIn {
    name: String,
    #[serde(default)]
    expires_in_s: Option<f64>,
}

/// `POST /api/pools/{id}/invites` `{"name": ..}`.
pub(crate) async fn invite(
    State(s): State<AppState>,
    id: Result<Path<i64>, PathRejection>,
    headers: HeaderMap,
    StrictJson(body): StrictJson<InviteIn>,
) -> Result<Response, ServiceError> {
    s.service.check_admin(token(&headers)?)?;
    let invite = s
        .service
        .invite(path_id(id)?, &body.name, body.expires_in_s)
        .await?;
    Ok((StatusCode::CREATED, Json(invite)).into_response())
}

/// `DELETE /api/invites/{id}`.
pub(crate) async fn revoke(
    State(s): State<AppState>,
    id: Result<Path<i64>, PathRejection>,
    headers: HeaderMap,
) -> Result<Response, ServiceError> {
    s.service.check_admin(token(&headers)?)?;
    let id = path_id(id)?;
    s.service.revoke(id).await?;
    Ok(Json(serde_json::json!({ "revoked": id })).into_response())
}

/// `GET /api/pools/{id}/stats`.
pub(crate) async fn stats(
    State(s): State<AppState>,
    id: Result<Path<i64>, PathRejection>,
    headers: HeaderMap,
) -> Result<Response, ServiceError> {
    s.service.check_admin(token(&headers)?)?;
    Ok(Json(s.service.stats(path_id(id)?).await?).into_response())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ExportIn {
    #[serde(default)]
    labels: ExportLabels,
}

/// `GET /api/pools/{id}/export?labels=majority|mean`: a dataset file.
pub(crate) async fn export(
    State(s): State<AppState>,
    id: Result<Path<i64>, PathRejection>,
    q: Result<Query<ExportIn>, QueryRejection>,
    headers: HeaderMap,
) -> Result<Response, ServiceError> {
    s.service.check_admin(token(&headers)?)?;
    let id = path_id(id)?;
    let labels = query(q)?.labels;
    let bytes = s.service.export(id, labels).await?;
    Ok((
        [
            (header::CONTENT_TYPE, "application/octet-stream".to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"pool-{id}-consensus.safetensors\""),
            ),
        ],
        bytes,
    )
        .into_response())
}

/// `GET /api/pools/{id}/tree`: the live tree, a tree file (`shared/FORMAT.md`).
pub(crate) async fn tree(
    State(s): State<AppState>,
    id: Result<Path<i64>, PathRejection>,
    headers: HeaderMap,
) -> Result<Response, ServiceError> {
    s.service.check_admin(token(&headers)?)?;
    let json = s.service.tree_json(path_id(id)?)?;
    Ok(([(header::CONTENT_TYPE, "application/json")], json).into_response())
}

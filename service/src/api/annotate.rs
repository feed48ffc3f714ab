//! The annotator's routes: join with an invite, the next pairs, their clips, answers.

use axum::extract::rejection::QueryRejection;
use axum::extract::{Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;

use crate::api::admin::query;
use crate::api::body::StrictJson;
use crate::api::{token, AppState};
use crate::error::ServiceError;
use crate::service::AnswerIn;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct JoinIn {
    invite: String,
}

/// `POST /api/join` `{"invite": ..}`.
pub(crate) async fn join(
    State(s): State<AppState>,
    StrictJson(body): StrictJson<JoinIn>,
) -> Result<Response, ServiceError> {
    Ok((
        StatusCode::CREATED,
        Json(s.service.join(&body.invite).await?),
    )
        .into_response())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct NextIn {
    #[serde(default)]
    count: Option<usize>,
}

/// `GET /api/next?count=K`.
pub(crate) async fn next(
    State(s): State<AppState>,
    q: Result<Query<NextIn>, QueryRejection>,
    headers: HeaderMap,
) -> Result<Response, ServiceError> {
    let t = token(&headers)?;
    let want = query(q)?.count.unwrap_or(1);
    Ok(Json(s.service.next(t, want).await?).into_response())
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct PairsIn {
    ids: String,
}

/// `GET /api/pairs?ids=3,17`: a dataset file of those pairs' clips.
pub(crate) async fn pairs(
    State(s): State<AppState>,
    q: Result<Query<PairsIn>, QueryRejection>,
    headers: HeaderMap,
) -> Result<Response, ServiceError> {
    let t = token(&headers)?;
    let ids = query(q)?.ids;
    let pairs: Vec<usize> = ids
        .split(',')
        .map(|p| p.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| ServiceError::bad("ids", "pair ids separated by commas", &ids))?;
    let bytes = s.service.pairs_file(t, &pairs)?;
    Ok(([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response())
}

/// `POST /api/answers` (one answer, [`AnswerIn`]): 201 when stored now, 200 for a retry of
/// one stored before.
pub(crate) async fn answer(
    State(s): State<AppState>,
    headers: HeaderMap,
    StrictJson(body): StrictJson<AnswerIn>,
) -> Result<Response, ServiceError> {
    let ack = s.service.answer(token(&headers)?, &body).await?;
    let status = if ack.duplicate {
        StatusCode::OK
    } else {
        StatusCode::CREATED
    };
    Ok((status, Json(ack)).into_response())
}

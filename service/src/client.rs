//! A running service, called as its admin: what the RLHF loop needs to post a round's queries
//! and collect the answers (`ddt-train loop cartpole --teacher service`). Every failure names
//! the endpoint and says the service's own message.

use std::time::Duration;

use serde::de::DeserializeOwned;

use crate::error::ServiceError;
use crate::service::{Batch, Invite, PoolStats, PoolSummary};

/// How long one call may take (a pool upload included).
const CALL_TIMEOUT: Duration = Duration::from_secs(60);

/// The admin's client of the service at `base` (`http://127.0.0.1:8080`).
#[derive(Debug, Clone)]
pub struct AdminClient {
    http: reqwest::Client,
    base: String,
    token: String,
}

impl AdminClient {
    /// A client of `base` with the admin `token`.
    pub fn new(base: &str, token: &str) -> Result<Self, ServiceError> {
        let base = base.trim_end_matches('/').to_string();
        if !(base.starts_with("http://") || base.starts_with("https://")) {
            return Err(ServiceError::bad(
                "the service's address",
                "http://HOST:PORT or https://...",
                format!("{base:?}"),
            ));
        }
        let http = reqwest::Client::builder()
            .timeout(CALL_TIMEOUT)
            .build()
            .map_err(|e| ServiceError::Remote {
                url: base.clone(),
                message: e.to_string(),
            })?;
        Ok(Self {
            http,
            base,
            token: token.trim().to_string(),
        })
    }

    async fn call<T: DeserializeOwned>(
        &self,
        method: reqwest::Method,
        path: &str,
        body: Option<Vec<u8>>,
        json: bool,
    ) -> Result<T, ServiceError> {
        let url = format!("{}{path}", self.base);
        let bytes = self.send(method, &url, body, json).await?;
        serde_json::from_slice(&bytes).map_err(|e| ServiceError::Remote {
            url,
            message: format!("an answer this client cannot read: {e}"),
        })
    }

    async fn send(
        &self,
        method: reqwest::Method,
        url: &str,
        body: Option<Vec<u8>>,
        json: bool,
    ) -> Result<Vec<u8>, ServiceError> {
        let remote = |message: String| ServiceError::Remote {
            url: url.to_string(),
            message,
        };
        let mut req = self.http.request(method, url).bearer_auth(&self.token);
        if let Some(b) = body {
            let kind = if json {
                "application/json"
            } else {
                "application/octet-stream"
            };
            req = req.header(reqwest::header::CONTENT_TYPE, kind).body(b);
        }
        let r = req.send().await.map_err(|e| {
            remote(format!(
                "no answer ({e}); is `ddt-train serve` running there?"
            ))
        })?;
        let status = r.status();
        let bytes = r.bytes().await.map_err(|e| remote(e.to_string()))?;
        if !status.is_success() {
            let said = serde_json::from_slice::<serde_json::Value>(&bytes)
                .ok()
                .and_then(|v| v["error"].as_str().map(str::to_string))
                .unwrap_or_else(|| String::from_utf8_lossy(&bytes).into_owned());
            return Err(remote(format!("{status}: {said}")));
        }
        Ok(bytes.to_vec())
    }

    /// Every pool.
    pub async fn pools(&self) -> Result<Vec<PoolSummary>, ServiceError> {
        self.call(reqwest::Method::GET, "/api/pools", None, false)
            .await
    }

    /// Uploads `file` as the pool `name` with `overlap` annotators per pair.
    pub async fn create_pool(
        &self,
        name: &str,
        overlap: usize,
        file: Vec<u8>,
    ) -> Result<PoolSummary, ServiceError> {
        crate::service::check_name("pool name", name)?;
        let path = format!("/api/pools?name={name}&overlap={overlap}");
        self.call(reqwest::Method::POST, &path, Some(file), false)
            .await
    }

    /// Grows pool `pool` by the pairs of `file` (nothing when that file is a batch already).
    pub async fn add_pairs(&self, pool: i64, file: Vec<u8>) -> Result<Batch, ServiceError> {
        let path = format!("/api/pools/{pool}/pairs");
        self.call(reqwest::Method::POST, &path, Some(file), false)
            .await
    }

    /// An invite link to `pool` for `name`.
    pub async fn invite(&self, pool: i64, name: &str) -> Result<Invite, ServiceError> {
        let body = serde_json::json!({ "name": name }).to_string().into_bytes();
        let path = format!("/api/pools/{pool}/invites");
        self.call(reqwest::Method::POST, &path, Some(body), true)
            .await
    }

    /// Pool `pool`'s results so far.
    pub async fn stats(&self, pool: i64) -> Result<PoolStats, ServiceError> {
        let path = format!("/api/pools/{pool}/stats");
        self.call(reqwest::Method::GET, &path, None, false).await
    }

    /// Pool `pool`'s consensus export (majority labels), a dataset file.
    pub async fn export(&self, pool: i64) -> Result<Vec<u8>, ServiceError> {
        let url = format!("{}/api/pools/{pool}/export", self.base);
        self.send(reqwest::Method::GET, &url, None, false).await
    }
}

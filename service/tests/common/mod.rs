//! What the service's tests share: a pool, a fresh database (SQLite, or PostgreSQL when
//! `DDT_TEST_POSTGRES` names a server), a running service and a small HTTP client.
#![allow(dead_code, missing_docs, clippy::unwrap_used)]

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use ddt_learn::dataset::file::dataset_bytes;
use ddt_learn::dataset::{
    DatasetMeta, ObservationStore, PairRecord, PreferenceDataset, SnippetRecord, Split,
};
use ddt_learn::rng::Rng;
use ddt_service::server::{start, Running, ServeConfig};
use ddt_service::service::ServiceSettings;
use ddt_service::store::{DbLocation, StoreLimits};

/// 24 snippets of 5 states with 3 features, 40 pairs; the true return is the sum of x0 - x2.
pub fn pool() -> PreferenceDataset {
    pool_of(40)
}

/// [`pool`] with `n` pairs (snippets repeat in several pairs).
pub fn pool_of(n: usize) -> PreferenceDataset {
    let mut rng = Rng::new(5);
    let mut observations = ObservationStore::new_f32(vec![3]);
    let mut snippets = Vec::new();
    for s in 0..24 {
        let mut ret = 0.0f32;
        for _ in 0..5 {
            let x: Vec<f32> = (0..3).map(|_| rng.range(-1.0, 1.0) as f32).collect();
            ret += x[0] - x[2];
            observations.push_f32(&x).unwrap();
        }
        snippets.push(SnippetRecord {
            offset: 5 * s,
            len: 5,
            true_return: ret,
        });
    }
    let pairs = (0..n)
        .map(|k| PairRecord {
            a: k % 24,
            b: (k * 7 + 5 + k / 24) % 24,
            label: 0.5,
            split: Split::Train,
        })
        .filter(|p| p.a != p.b)
        .collect();
    let mut meta = DatasetMeta::new("tiny", "service tests", Some(5), "unlabelled");
    meta.feature_names = vec!["x0".into(), "x1".into(), "x2".into()];
    PreferenceDataset {
        observations,
        steps: (0..120).collect(),
        snippets,
        pairs,
        observation_classes: None,
        meta,
    }
}

pub fn pool_bytes() -> Vec<u8> {
    dataset_bytes(Path::new("tiny.safetensors"), &pool()).unwrap()
}

pub fn pool_bytes_of(n: usize) -> Vec<u8> {
    dataset_bytes(Path::new("tiny.safetensors"), &pool_of(n)).unwrap()
}

/// A fresh directory under the system's temporary one.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "ddt-service-{name}-{}-{}",
        std::process::id(),
        ddt_service::clock::now_ms()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The PostgreSQL server of `DDT_TEST_POSTGRES`, if the test command started one.
pub fn postgres() -> Option<String> {
    std::env::var("DDT_TEST_POSTGRES")
        .ok()
        .filter(|s| !s.is_empty())
}

/// A new, empty database: a SQLite file in `dir`, or a new database on the PostgreSQL server.
pub async fn fresh_db(dir: &Path, name: &str) -> DbLocation {
    match postgres() {
        None => DbLocation::parse(dir.join("labels.sqlite").to_str().unwrap()).unwrap(),
        Some(server) => {
            sqlx::any::install_default_drivers();
            let db = format!("t_{name}_{}", ddt_service::clock::now_ms());
            let mut conn = <sqlx::AnyConnection as sqlx::Connection>::connect(&server)
                .await
                .unwrap();
            sqlx::Executor::execute(&mut conn, format!("CREATE DATABASE {db}").as_str())
                .await
                .unwrap();
            let (base, query) = server.split_once('?').unwrap_or((server.as_str(), ""));
            let root = base.rsplit_once('/').unwrap().0;
            let url = if query.is_empty() {
                format!("{root}/{db}")
            } else {
                format!("{root}/{db}?{query}")
            };
            DbLocation::parse(&url).unwrap()
        }
    }
}

pub fn config(dir: &Path, db: &DbLocation) -> ServeConfig {
    ServeConfig {
        addr: SocketAddr::from(([127, 0, 0, 1], 0)),
        db: db.clone(),
        admin_token_file: Some(dir.join("admin-token")),
        www: None,
        allow_origins: vec!["http://allowed.example".into()],
        settings: ServiceSettings {
            overlap: 1,
            retrain_every: 20,
            lease_ms: 600_000,
            invite_ms: 86_400_000,
            public_url: "http://127.0.0.1:8080".into(),
        },
        max_pool_bytes: 1 << 20,
        limits: StoreLimits::default(),
    }
}

pub async fn serve(config: ServeConfig) -> (Running, Client) {
    let admin = std::fs::read_to_string(config.admin_token_file.as_ref().unwrap()).ok();
    let running = start(config.clone()).await.unwrap();
    let admin = running
        .new_admin_token
        .clone()
        .or(admin.map(|s| s.trim().to_string()))
        .unwrap();
    let client = Client {
        http: reqwest::Client::new(),
        base: format!("http://{}", running.addr),
        admin,
    };
    (running, client)
}

#[derive(Debug, Clone)]
pub struct Client {
    pub http: reqwest::Client,
    pub base: String,
    pub admin: String,
}

/// A response's status and JSON body.
pub async fn parts(r: reqwest::Response) -> (u16, serde_json::Value) {
    let status = r.status().as_u16();
    let bytes = r.bytes().await.unwrap();
    (
        status,
        serde_json::from_slice(&bytes).unwrap_or(serde_json::Value::Null),
    )
}

impl Client {
    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    pub async fn upload(&self, query: &str, bytes: Vec<u8>) -> (u16, serde_json::Value) {
        parts(
            self.http
                .post(self.url(&format!("/api/pools?{query}")))
                .bearer_auth(&self.admin)
                .body(bytes)
                .send()
                .await
                .unwrap(),
        )
        .await
    }

    pub async fn admin_get(&self, path: &str) -> (u16, serde_json::Value) {
        parts(
            self.http
                .get(self.url(path))
                .bearer_auth(&self.admin)
                .send()
                .await
                .unwrap(),
        )
        .await
    }

    /// An invite for `name`, joined: the annotator's token.
    pub async fn annotator(&self, pool: i64, name: &str) -> String {
        let (s, inv) = parts(
            self.http
                .post(self.url(&format!("/api/pools/{pool}/invites")))
                .bearer_auth(&self.admin)
                .json(&serde_json::json!({ "name": name }))
                .send()
                .await
                .unwrap(),
        )
        .await;
        assert_eq!(s, 201, "{inv}");
        let (s, joined) = parts(
            self.http
                .post(self.url("/api/join"))
                .json(&serde_json::json!({ "invite": inv["invite"] }))
                .send()
                .await
                .unwrap(),
        )
        .await;
        assert_eq!(s, 201, "{joined}");
        joined["token"].as_str().unwrap().to_string()
    }

    pub async fn next(&self, token: &str, count: usize) -> (u16, serde_json::Value) {
        parts(
            self.http
                .get(self.url(&format!("/api/next?count={count}")))
                .bearer_auth(token)
                .send()
                .await
                .unwrap(),
        )
        .await
    }

    pub async fn answer(&self, token: &str, body: serde_json::Value) -> (u16, serde_json::Value) {
        parts(
            self.http
                .post(self.url("/api/answers"))
                .bearer_auth(token)
                .json(&body)
                .send()
                .await
                .unwrap(),
        )
        .await
    }
}

/// The answers table's row count, read by a connection of the test's own.
pub async fn stored_answers(db: &DbLocation) -> i64 {
    sqlx::any::install_default_drivers();
    let mut conn = <sqlx::AnyConnection as sqlx::Connection>::connect(&db.url)
        .await
        .unwrap();
    let row = sqlx::query("SELECT COUNT(*) FROM answers")
        .fetch_one(&mut conn)
        .await
        .unwrap();
    sqlx::Row::get::<i64, _>(&row, 0)
}

//! A load generator for the service, loopback only and bounded in answers and time: `n`
//! annotators join one pool and answer as fast as the service hands out pairs (each asks
//! `/api/next` for a few pairs, answers them one request each, asks again). It keeps what the
//! service acknowledged and what it did not, so a test can kill the service mid-load and check
//! the database against both.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::error::ServiceError;
use crate::service::AnswerIn;

/// How much load, for how long.
#[derive(Debug, Clone, Copy)]
pub struct LoadLimits {
    /// Stop after this many seconds.
    pub seconds: f64,
    /// Stop after this many acknowledged answers (all annotators together).
    pub max_answers: usize,
    /// Pairs each `/api/next` asks for.
    pub held: usize,
}

/// One annotator of the load.
#[derive(Debug, Clone)]
pub struct LoadAnnotator {
    /// Its token.
    pub token: String,
    /// Its name.
    pub name: String,
}

/// What a load run saw.
#[derive(Debug, Default)]
pub struct LoadOutcome {
    /// Client ids the service acknowledged.
    pub acked: Vec<String>,
    /// Answers sent but not acknowledged (the connection failed, or a 5xx): annotator index
    /// and the answer, to send again.
    pub unacked: Vec<(usize, AnswerIn)>,
    /// Milliseconds from sending an answer to its acknowledgement.
    pub answer_ms: Vec<f64>,
    /// Milliseconds of each `/api/next`.
    pub next_ms: Vec<f64>,
    /// Wall time, seconds.
    pub seconds: f64,
    /// Failures by kind.
    pub errors: BTreeMap<String, usize>,
}

/// The numbers a benchmark prints.
#[derive(Debug, Clone, Serialize)]
pub struct LoadReport {
    /// Annotators.
    pub annotators: usize,
    /// Acknowledged answers.
    pub answers: usize,
    /// Wall time, seconds.
    pub seconds: f64,
    /// Acknowledged answers per second.
    pub per_second: f64,
    /// Answer latency percentiles, ms.
    pub answer_p50_ms: f64,
    /// 99th percentile.
    pub answer_p99_ms: f64,
    /// The slowest.
    pub answer_max_ms: f64,
    /// `/api/next` latency, 50th and 99th percentile, ms.
    pub next_p50_ms: f64,
    /// 99th percentile.
    pub next_p99_ms: f64,
    /// Failed requests.
    pub errors: usize,
}

/// The `q`-quantile (nearest rank) of `v`; 0 for none.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let rank = ((q * s.len() as f64).ceil() as usize).clamp(1, s.len());
    s[rank - 1]
}

impl LoadOutcome {
    /// The summary.
    pub fn report(&self, annotators: usize) -> LoadReport {
        LoadReport {
            annotators,
            answers: self.acked.len(),
            seconds: self.seconds,
            per_second: self.acked.len() as f64 / self.seconds.max(1e-9),
            answer_p50_ms: quantile(&self.answer_ms, 0.5),
            answer_p99_ms: quantile(&self.answer_ms, 0.99),
            answer_max_ms: quantile(&self.answer_ms, 1.0),
            next_p50_ms: quantile(&self.next_ms, 0.5),
            next_p99_ms: quantile(&self.next_ms, 0.99),
            errors: self.errors.values().sum(),
        }
    }
}

/// Whether `base` (`http://HOST:PORT`) names this machine: `localhost`, 127.0.0.0/8 or `[::1]`.
fn is_loopback(base: &str) -> bool {
    let Some(rest) = base.strip_prefix("http://") else {
        return false;
    };
    let authority = rest.split('/').next().unwrap_or("");
    if let Some(v6) = authority.strip_prefix('[') {
        return v6.split(']').next() == Some("::1");
    }
    let host = authority.split(':').next().unwrap_or("");
    host == "localhost"
        || host
            .parse::<std::net::Ipv4Addr>()
            .is_ok_and(|ip| ip.is_loopback())
}

fn refuse_remote(base: &str) -> Result<(), ServiceError> {
    if is_loopback(base) {
        Ok(())
    } else {
        Err(ServiceError::Config {
            what: "load target".into(),
            expected: "a loopback address (http://127.0.0.1:PORT): the load generator sends \
                       traffic to this machine only"
                .into(),
            found: base.into(),
        })
    }
}

async fn json_of(r: reqwest::Response) -> Result<(u16, serde_json::Value), reqwest::Error> {
    let status = r.status().as_u16();
    let bytes = r.bytes().await?;
    Ok((
        status,
        serde_json::from_slice(&bytes).unwrap_or(serde_json::Value::Null),
    ))
}

/// `n` annotators named `{prefix}-{k}` join pool `pool` through invites the admin makes.
pub async fn join_annotators(
    http: &reqwest::Client,
    base: &str,
    admin: &str,
    pool: i64,
    n: usize,
    prefix: &str,
) -> Result<Vec<LoadAnnotator>, ServiceError> {
    refuse_remote(base)?;
    let failed = |what: &str, e: String| ServiceError::Stopped(format!("{what}: {e}"));
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let name = format!("{prefix}-{k}");
        let r = http
            .post(format!("{base}/api/pools/{pool}/invites"))
            .bearer_auth(admin)
            .json(&serde_json::json!({ "name": name }))
            .send()
            .await
            .map_err(|e| failed("invite", e.to_string()))?;
        let (_, inv) = json_of(r)
            .await
            .map_err(|e| failed("invite", e.to_string()))?;
        let r = http
            .post(format!("{base}/api/join"))
            .json(&serde_json::json!({ "invite": inv["invite"] }))
            .send()
            .await
            .map_err(|e| failed("join", e.to_string()))?;
        let (_, joined) = json_of(r)
            .await
            .map_err(|e| failed("join", e.to_string()))?;
        let token = joined["token"]
            .as_str()
            .ok_or_else(|| failed("join", joined.to_string()))?;
        out.push(LoadAnnotator {
            token: token.into(),
            name,
        });
    }
    Ok(out)
}

struct Shared {
    outcome: Mutex<LoadOutcome>,
    acked: AtomicUsize,
    limits: LoadLimits,
    until: Instant,
    /// Makes this run's client ids its own (ids are unique across a database).
    tag: String,
}

impl Shared {
    fn done(&self) -> bool {
        Instant::now() >= self.until
            || self.acked.load(Ordering::Relaxed) >= self.limits.max_answers
    }

    fn error(&self, kind: String) {
        let mut o = self.outcome.lock().unwrap_or_else(|e| e.into_inner());
        *o.errors.entry(kind).or_default() += 1;
    }
}

async fn one_annotator(
    http: reqwest::Client,
    base: String,
    k: usize,
    a: LoadAnnotator,
    s: Arc<Shared>,
) {
    let mut n = 0usize;
    while !s.done() {
        let t0 = Instant::now();
        let next = http
            .get(format!("{base}/api/next?count={}", s.limits.held))
            .bearer_auth(&a.token)
            .send()
            .await;
        let (status, body) = match next {
            Ok(r) => json_of(r).await.unwrap_or((0, serde_json::Value::Null)),
            Err(_) => (0, serde_json::Value::Null),
        };
        if status != 200 {
            s.error(format!("next {status}"));
            tokio::time::sleep(Duration::from_millis(20)).await;
            continue;
        }
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        s.outcome
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .next_ms
            .push(ms);
        let pairs: Vec<i64> = body["pairs"]
            .as_array()
            .map(|v| v.iter().filter_map(|p| p["pair"].as_i64()).collect())
            .unwrap_or_default();
        if pairs.is_empty() {
            break; // nothing left for this annotator
        }
        for pair in pairs {
            if s.done() {
                return;
            }
            n += 1;
            let answer = AnswerIn {
                client_id: format!("{}-{}-{n}", s.tag, a.name),
                pair,
                answer: if (pair + k as i64) % 3 == 0 {
                    "left"
                } else {
                    "right"
                }
                .into(),
                shown_swapped: pair % 2 == 0,
                took_ms: 1,
                pool: None,
            };
            let t0 = Instant::now();
            let sent = http
                .post(format!("{base}/api/answers"))
                .bearer_auth(&a.token)
                .json(&answer)
                .send()
                .await;
            let status = match sent {
                Ok(r) => r.status().as_u16(),
                Err(_) => 0,
            };
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            let mut o = s.outcome.lock().unwrap_or_else(|e| e.into_inner());
            if status == 200 || status == 201 {
                o.answer_ms.push(ms);
                o.acked.push(answer.client_id);
                s.acked.fetch_add(1, Ordering::Relaxed);
            } else {
                *o.errors.entry(format!("answer {status}")).or_default() += 1;
                o.unacked.push((k, answer));
            }
        }
    }
}

/// Runs the load against the service at `base` until `limits` says stop.
pub async fn drive(
    http: &reqwest::Client,
    base: &str,
    annotators: &[LoadAnnotator],
    limits: LoadLimits,
) -> Result<LoadOutcome, ServiceError> {
    refuse_remote(base)?;
    let start = Instant::now();
    let shared = Arc::new(Shared {
        outcome: Mutex::new(LoadOutcome::default()),
        acked: AtomicUsize::new(0),
        limits,
        until: start + Duration::from_secs_f64(limits.seconds),
        tag: format!("r{}", crate::clock::now_ms()),
    });
    let tasks: Vec<_> = annotators
        .iter()
        .enumerate()
        .map(|(k, a)| {
            tokio::spawn(one_annotator(
                http.clone(),
                base.to_string(),
                k,
                a.clone(),
                shared.clone(),
            ))
        })
        .collect();
    for t in tasks {
        let _ = t.await;
    }
    let mut outcome =
        std::mem::take(&mut *shared.outcome.lock().unwrap_or_else(|e| e.into_inner()));
    outcome.seconds = start.elapsed().as_secs_f64();
    Ok(outcome)
}

#[cfg(test)]
mod tests {
    use super::is_loopback;

    #[test]
    fn only_this_machine_is_a_load_target() {
        for ok in [
            "http://127.0.0.1:8080",
            "http://127.3.4.5",
            "http://localhost:9/api",
            "http://[::1]:80",
        ] {
            assert!(is_loopback(ok), "{ok}");
        }
        for no in [
            "http://localhost.example.com:80",
            "http://127.0.0.1.example.com",
            "http://10.0.0.1:8080",
            "https://127.0.0.1",
            "http://[::2]:80",
            "127.0.0.1:80",
        ] {
            assert!(!is_loopback(no), "{no}");
        }
    }
}

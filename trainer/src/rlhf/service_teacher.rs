//! People through the label service as the loop's teacher (`--teacher service`): a run has one
//! pool on the service, made by its first asking round (with the invite links it was told to
//! make, written to `invites.json`) and grown by each later round's queries, so the people keep
//! one link for the whole run and their label tab finds each round's pairs when they come. The
//! round waits until every query has `overlap` answers, or until its deadline when at least
//! `min_answers` have one; then it takes the service's consensus export (majority per pair,
//! kept as `answers.safetensors` in the round's directory) of the round's pairs. A resumed run
//! posts the same queries again, which the service recognises (a batch is named by its file's
//! fingerprint): nothing is asked twice.

use std::path::Path;
use std::time::{Duration, Instant};

use ddt_learn::dataset::file::parse_dataset;
use ddt_learn::dataset::merge::labelling_of;
use ddt_service::client::AdminClient;
use ddt_service::service::Batch;

use super::config::ServiceTeacher;
use crate::error::TrainerError;

/// How often the round looks at the service's counts.
const POLL: Duration = Duration::from_millis(500);
/// How long the service may be away while a round waits (a restart) before the run stops.
const AWAY: Duration = Duration::from_secs(120);

fn admin_token(spec: &ServiceTeacher) -> Result<String, TrainerError> {
    let f = &spec.admin_token_file;
    let text = std::fs::read_to_string(f).map_err(TrainerError::io(f))?;
    let token = text.trim().to_string();
    if !token.starts_with("ddt_admin_") {
        return Err(TrainerError::invalid(
            f,
            "its text",
            "the service's admin token (ddt_admin_..., as `serve --admin-token-file` writes it)",
            format!("{} characters that are not one", token.len()),
        ));
    }
    Ok(token)
}

/// The round's queries (`queries`, the file at `queries_path` in `round_dir`) answered by
/// people through the service: (query, P(b preferred)) and where they came from.
pub fn ask_service(
    spec: &ServiceTeacher,
    round_dir: &Path,
    queries: &[u8],
    note: &dyn Fn(&str),
) -> Result<(Vec<(usize, f32)>, String), TrainerError> {
    let client = AdminClient::new(&spec.url, &admin_token(spec)?)?;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(TrainerError::io("a tokio runtime"))?;
    let batch = rt.block_on(post(&client, spec, round_dir, queries, note))?;
    let (first, n) = (batch.first_pair, batch.pairs);
    note(&format!(
        "{n} queries are pairs {first}..{} of pool {:?} (id {}) at {}{}",
        first + n,
        spec.pool,
        batch.pool.id,
        spec.url,
        if batch.added {
            ""
        } else {
            " (posted before this resume)"
        }
    ));
    rt.block_on(wait(&client, spec, &batch, note))?;
    let export = rt.block_on(client.export(batch.pool.id))?;
    let path = round_dir.join("answers.safetensors");
    std::fs::create_dir_all(round_dir).map_err(TrainerError::io(round_dir))?;
    ddt_core::io::write_atomic(&path, &export).map_err(TrainerError::io(&path))?;
    let answers = round_answers(&path, &export, first, n)?;
    Ok((
        answers,
        format!(
            "the label service's pool {} (pairs {first}..{})",
            spec.pool,
            first + n
        ),
    ))
}

/// Posts the queries: a new pool (and its invites) on the first round, a batch after.
async fn post(
    client: &AdminClient,
    spec: &ServiceTeacher,
    round_dir: &Path,
    queries: &[u8],
    note: &dyn Fn(&str),
) -> Result<Batch, TrainerError> {
    let pools = client.pools().await?;
    if let Some(p) = pools.iter().find(|p| p.name == spec.pool) {
        return Ok(client.add_pairs(p.id, queries.to_vec()).await?);
    }
    let pool = client
        .create_pool(&spec.pool, spec.overlap, queries.to_vec())
        .await?;
    let mut links = Vec::new();
    for name in &spec.invites {
        let invite = client.invite(pool.id, name).await?;
        note(&format!("invite for {name}: {}", invite.url));
        links.push(serde_json::json!({ "name": name, "url": invite.url,
                                       "expires_ms": invite.expires_ms }));
    }
    // Beside the run's rounds: the links are secrets, shown to the run's owner only.
    let file = round_dir
        .parent()
        .and_then(Path::parent)
        .unwrap_or(round_dir)
        .join("invites.json");
    let text = serde_json::to_string_pretty(&links)
        .map_err(|e| TrainerError::input("invites", "JSON", e))?;
    ddt_core::io::write_atomic(&file, text.as_bytes()).map_err(TrainerError::io(&file))?;
    Ok(Batch {
        first_pair: 0,
        pairs: pool.pairs,
        fingerprint: pool.fingerprint.clone(),
        added: true,
        pool,
    })
}

/// Waits until the batch's queries are answered (or the deadline, with enough answered).
async fn wait(
    client: &AdminClient,
    spec: &ServiceTeacher,
    batch: &Batch,
    note: &dyn Fn(&str),
) -> Result<(), TrainerError> {
    let started = Instant::now();
    let mut last_ok = Instant::now();
    let mut told = None;
    loop {
        match client.stats(batch.pool.id).await {
            Ok(stats) => {
                last_ok = Instant::now();
                let mine = stats
                    .batches
                    .iter()
                    .find(|b| b.fingerprint == batch.fingerprint)
                    .ok_or_else(|| {
                        TrainerError::input(
                            format!("pool {:?} at {}", spec.pool, spec.url),
                            format!("a batch {}", batch.fingerprint),
                            "none (was the pool replaced?)",
                        )
                    })?;
                if told != Some((mine.answered, mine.complete)) {
                    told = Some((mine.answered, mine.complete));
                    note(&format!(
                        "{} of {} queries answered, {} by {} people",
                        mine.answered, mine.to_label, mine.complete, spec.overlap
                    ));
                }
                if mine.complete >= mine.to_label {
                    return Ok(());
                }
                if spec
                    .timeout_seconds
                    .is_some_and(|t| started.elapsed() >= Duration::from_secs(t))
                {
                    if mine.answered >= spec.min_answers {
                        return Ok(());
                    }
                    return Err(TrainerError::input(
                        format!("the answers in pool {:?} at {}", spec.pool, spec.url),
                        format!(
                            "at least {} of the round's {} queries answered within {} s \
                             (--min-answers, --answers-timeout; --resume waits again)",
                            spec.min_answers,
                            mine.to_label,
                            spec.timeout_seconds.unwrap_or(0)
                        ),
                        mine.answered,
                    ));
                }
            }
            Err(e) if last_ok.elapsed() < AWAY => {
                if told.is_some() {
                    note(&format!("the service is away, waiting: {e}"));
                    told = None;
                }
            }
            Err(e) => return Err(e.into()),
        }
        tokio::time::sleep(POLL).await;
    }
}

/// The labels of pool pairs `first .. first + n` in the export at `path` (`bytes`), as
/// (query, label).
fn round_answers(
    path: &Path,
    bytes: &[u8],
    first: usize,
    n: usize,
) -> Result<Vec<(usize, f32)>, TrainerError> {
    let d = parse_dataset(path, bytes)?;
    let l = labelling_of(path, &d)?;
    let mut out = Vec::new();
    for (k, &pair) in l.source_pairs.iter().enumerate() {
        if (first..first + n).contains(&pair) {
            out.push((pair - first, d.pairs[k].label));
        }
    }
    out.sort_by_key(|a| a.0);
    Ok(out)
}

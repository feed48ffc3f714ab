//! The RLHF loop with people through the label service (`loop cartpole --teacher service`):
//! `ddt-train serve` as a process, the loop making the run's pool and an invite, a person
//! (this test, through the annotator API, following the true returns) labelling each round's
//! queries as they come. First nobody answers and the round's deadline stops the run with the
//! counts named; then the run resumes with the person there: the re-posted round adds nothing to
//! the pool, every round's labels are the person's, and the pool's batches are the rounds'.
#![allow(missing_docs, clippy::unwrap_used)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use ddt_learn::dataset::file::{fingerprint, parse_dataset, read_dataset};
use ddt_learn::dataset::PreferenceDataset;
use ddt_service::client::AdminClient;

mod common;

fn loop_args(base: &str, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = [
        "loop",
        "cartpole",
        "--preset",
        "fast",
        "--labels",
        "10,20",
        "--per-round",
        "10",
        "--steps-per-round",
        "512",
        "--eval-episodes",
        "3",
        "--progress",
        "silent",
        "--out",
        "lp",
        "--teacher",
        "service",
        "--service",
        base,
        "--admin-token-file",
        "admin-token",
        "--invite",
        "ada",
        "--answers-timeout",
        "3",
        "--min-answers",
        "10",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// The rounds' queries written so far, by fingerprint (the service's batch names).
fn queries_by_fingerprint(run: &Path) -> HashMap<String, PreferenceDataset> {
    let mut out = HashMap::new();
    for r in 1..10 {
        let f = run.join(format!("rounds/{r:03}/queries.safetensors"));
        if let Ok(bytes) = std::fs::read(&f) {
            out.insert(fingerprint(&bytes), parse_dataset(&f, &bytes).unwrap());
        }
    }
    out
}

fn preference(d: &PreferenceDataset, a: usize, b: usize) -> f32 {
    let (ra, rb) = (d.snippets[a].true_return, d.snippets[b].true_return);
    if rb > ra {
        1.0
    } else if rb < ra {
        0.0
    } else {
        0.5
    }
}

/// A person: joins with the run's invite and answers every pair handed out by the true
/// returns of the round it came from, until `stop`.
async fn person(base: String, admin: AdminClient, run: PathBuf, stop: Arc<AtomicBool>) -> usize {
    let http = reqwest::Client::new();
    let invites = run.join("invites.json");
    while !invites.exists() {
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let links: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&invites).unwrap()).unwrap();
    let invite = links[0]["url"]
        .as_str()
        .unwrap()
        .split("invite=")
        .nth(1)
        .unwrap();
    let joined: serde_json::Value = http
        .post(format!("{base}/api/join"))
        .json(&serde_json::json!({ "invite": invite }))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let token = joined["token"].as_str().unwrap().to_string();
    let pool = joined["pool"]["id"].as_i64().unwrap();
    let mut given = 0;
    while !stop.load(Ordering::Relaxed) {
        let next: serde_json::Value = http
            .get(format!("{base}/api/next?count=24"))
            .bearer_auth(&token)
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let pairs: Vec<usize> = next["pairs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p["pair"].as_u64().unwrap() as usize)
            .collect();
        if pairs.is_empty() {
            tokio::time::sleep(Duration::from_millis(100)).await;
            continue;
        }
        let batches = admin.stats(pool).await.unwrap().batches;
        let queries = queries_by_fingerprint(&run);
        for p in pairs {
            let b = batches
                .iter()
                .find(|b| (b.first_pair..b.first_pair + b.pairs).contains(&p))
                .unwrap();
            let d = &queries[&b.fingerprint];
            let q = d.pairs[p - b.first_pair];
            let label = preference(d, q.a, q.b);
            let answer = if label == 1.0 {
                "right"
            } else if label == 0.0 {
                "left"
            } else {
                "equal"
            };
            let r = http
                .post(format!("{base}/api/answers"))
                .bearer_auth(&token)
                .json(
                    &serde_json::json!({ "client_id": format!("ada-{p}"), "pair": p,
                    "answer": answer, "shown_swapped": false, "took_ms": 700 }),
                )
                .send()
                .await
                .unwrap();
            assert_eq!(r.status(), 201);
            given += 1;
        }
    }
    given
}

#[test]
fn people_drive_the_loop_through_the_label_service() {
    let dir = common::fresh("loop-service", "people");
    let db = dir.join("labels.sqlite");
    let (_service, base) = common::serve(&dir, db.to_str().unwrap(), &["--retrain-every", "0"]);
    let admin_token = std::fs::read_to_string(dir.join("admin-token")).unwrap();
    let admin = AdminClient::new(&base, &admin_token).unwrap();
    let run = dir.join("lp/seed-0");

    // Nobody answers: round 1's deadline stops the run, naming the counts.
    let out = common::run(
        &loop_args(&base, &[])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
        &dir,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("at least 10 of the round's 10 queries answered within 3 s")
            && err.contains("found 0"),
        "{err}"
    );
    assert!(run.join("invites.json").exists());

    // The person is there now; the run resumes.
    let stop = Arc::new(AtomicBool::new(false));
    let rt = tokio::runtime::Runtime::new().unwrap();
    let ada = rt.spawn(person(
        base.clone(),
        admin.clone(),
        run.clone(),
        stop.clone(),
    ));
    let started = Instant::now();
    let text = common::ok(
        &loop_args(&base, &["--resume"])
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
        &dir,
    );
    stop.store(true, Ordering::Relaxed);
    let given = rt.block_on(ada).unwrap();
    assert!(started.elapsed() < Duration::from_secs(300), "{text}");

    // One pool, a batch per asking round (round 1 posted twice, kept once), all answered.
    let pools = rt.block_on(admin.pools()).unwrap();
    assert_eq!(pools.len(), 1);
    assert_eq!(pools[0].name, "lp-seed-0");
    let stats = rt.block_on(admin.stats(pools[0].id)).unwrap();
    let queries = queries_by_fingerprint(&run);
    assert_eq!(stats.batches.len(), 2);
    assert_eq!(queries.len(), 2);
    assert!(stats
        .batches
        .iter()
        .all(|b| b.complete == b.pairs && queries.contains_key(&b.fingerprint)));
    assert_eq!(given, 20);

    // The loop's labels are the person's answers: the true returns' preferences.
    let labels = read_dataset(&run.join("rounds/002/labels.safetensors")).unwrap();
    assert_eq!(labels.pairs.len(), 20);
    for p in &labels.pairs {
        assert_eq!(p.label, preference(&labels, p.a, p.b));
    }
    assert!(
        labels
            .meta
            .labeler
            .contains("label service's pool lp-seed-0"),
        "{}",
        labels.meta.labeler
    );
    let rounds: Vec<serde_json::Value> =
        serde_json::from_slice(&std::fs::read(run.join("rounds.json")).unwrap()).unwrap();
    assert_eq!(rounds.len(), 4);
    assert_eq!(rounds[2]["labels_after"], 20);
    assert!(run.join("rounds/001/answers.safetensors").exists());
}

/// [`loop_args`] with `flag`'s value replaced (or the flag added).
fn with(base: &str, flag: &str, value: &str) -> Vec<String> {
    let mut a = loop_args(base, &[]);
    match a.iter().position(|x| x == flag) {
        Some(k) => a[k + 1] = value.to_string(),
        None => a.extend([flag.to_string(), value.to_string()]),
    }
    a
}

#[test]
fn bad_service_settings_are_refused_before_any_round() {
    let dir = common::fresh("loop-service", "bad");
    std::fs::write(dir.join("admin-token"), "ddt_admin_x\n").unwrap();
    std::fs::write(dir.join("not-a-token"), "hello\n").unwrap();
    let base = "http://127.0.0.1:9";
    let cases: [(Vec<String>, &str); 6] = [
        (
            loop_args(base, &[])
                .into_iter()
                .filter(|a| a != "--service" && a != base)
                .collect(),
            "--teacher service needs --service URL",
        ),
        (
            with(base, "--admin-token-file", "missing-token"),
            "--admin-token-file missing-token",
        ),
        (
            with(base, "--admin-token-file", "not-a-token"),
            "expected the service's admin token",
        ),
        (
            with(base, "--invite", "a/b"),
            "--invite: expected 1 to 64 letters",
        ),
        (
            with(base, "--min-answers", "11"),
            "--min-answers: expected 1 to --per-round (10)",
        ),
        (
            with(base, "--service-pool", "../x"),
            "--service-pool: expected 1 to 64 letters",
        ),
    ];
    for (args, says) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let err = common::refused(&args, &dir);
        assert!(err.contains(says), "{args:?}: {err}");
    }
    // A service that is not there: the first asking round names it.
    let args = loop_args(base, &[]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let err = common::refused(&args, &dir);
    assert!(
        err.contains("the label service at http://127.0.0.1:9/api/pools: no answer"),
        "{err}"
    );
}

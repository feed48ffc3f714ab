//! `ddt-train serve` as a process: killed with SIGKILL in the middle of a load of 20
//! annotators, restarted on the same database, and then every answer it acknowledged is stored
//! exactly once, and the answers it did not acknowledge, sent again, are stored once too
//! (SQLite; PostgreSQL as well when the test command sets `DDT_TEST_POSTGRES`). Plus
//! `serve export` from the command line, read back by the dataset reader.
#![allow(missing_docs, clippy::unwrap_used)]

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

mod common;

use ddt_service::load::{drive, join_annotators, LoadLimits};
use ddt_service::store::{DbLocation, Store, StoreLimits};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ddt-serve-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The client ids of pool `pool`'s stored answers.
async fn stored(db: &DbLocation, pool: i64) -> Vec<String> {
    let store = Store::open(db, StoreLimits::default()).await.unwrap();
    let ids = store
        .answers(Some(pool))
        .await
        .unwrap()
        .into_iter()
        .map(|a| a.client_id)
        .collect();
    store.close().await;
    ids
}

async fn kill_mid_load(name: &str, db_arg: &str) {
    let dir = temp_dir(name);
    let db = DbLocation::parse(db_arg).unwrap();
    let (mut child, base) = common::serve(&dir, db_arg, &[]);
    let admin = std::fs::read_to_string(dir.join("admin-token"))
        .unwrap()
        .trim()
        .to_string();
    let http = reqwest::Client::new();
    let pool = std::fs::read(repo().join("www/pools/cartpole.safetensors")).unwrap();
    // A name of its own: a PostgreSQL server may hold earlier runs' pools.
    let pool_name = format!("{name}-{}", ddt_service::clock::now_ms());
    let r = http
        .post(format!("{base}/api/pools?name={pool_name}&overlap=20"))
        .bearer_auth(&admin)
        .body(pool)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let id = r.json::<serde_json::Value>().await.unwrap()["id"]
        .as_i64()
        .unwrap();
    let people = join_annotators(&http, &base, &admin, id, 20, "load")
        .await
        .unwrap();
    let limits = LoadLimits {
        seconds: 4.0,
        max_answers: 1_000_000,
        held: 4,
    };
    let load = {
        let (http, base, people) = (http.clone(), base.clone(), people.clone());
        tokio::spawn(async move { drive(&http, &base, &people, limits).await.unwrap() })
    };
    tokio::time::sleep(Duration::from_millis(1500)).await;
    child.0.kill().unwrap(); // SIGKILL
    child.0.wait().unwrap();
    let outcome = load.await.unwrap();
    assert!(
        outcome.acked.len() > 100,
        "the load ran before the kill: {}",
        outcome.acked.len()
    );
    assert!(!outcome.errors.is_empty(), "the kill interrupted it");

    let after_kill = stored(&db, id).await;
    let unique: HashSet<&String> = after_kill.iter().collect();
    assert_eq!(unique.len(), after_kill.len(), "no answer stored twice");
    for a in &outcome.acked {
        assert!(
            unique.contains(a),
            "acknowledged answer {a} missing after the kill"
        );
    }
    // At most the answers in flight were stored without an acknowledgement.
    assert!(after_kill.len() <= outcome.acked.len() + outcome.unacked.len());

    // Restarted, the service takes the unacknowledged answers again: each stored once.
    let (child, base) = common::serve(&dir, db_arg, &[]);
    let mut duplicates = 0;
    for (k, answer) in &outcome.unacked {
        let r = http
            .post(format!("{base}/api/answers"))
            .bearer_auth(&people[*k].token)
            .json(answer)
            .send()
            .await
            .unwrap();
        let status = r.status().as_u16();
        assert!(
            status == 200 || status == 201,
            "{status}: {}",
            r.text().await.unwrap()
        );
        duplicates += usize::from(status == 200);
    }
    drop(child);
    let all = stored(&db, id).await;
    let expected: HashSet<&String> = outcome
        .acked
        .iter()
        .chain(outcome.unacked.iter().map(|(_, a)| &a.client_id))
        .collect();
    assert_eq!(all.len(), expected.len());
    assert_eq!(all.iter().collect::<HashSet<_>>(), expected);
    assert_eq!(
        duplicates,
        after_kill.len() - outcome.acked.len(),
        "stored but unacknowledged: a retry finds them"
    );
    eprintln!(
        "{name}: {} acknowledged before the kill, {} unacknowledged ({duplicates} of them stored already)",
        outcome.acked.len(),
        outcome.unacked.len()
    );

    // The consensus from the command line.
    let out = dir.join("consensus.safetensors");
    let status = Command::new(env!("CARGO_BIN_EXE_ddt-train"))
        .args([
            "serve", "export", "--db", db_arg, "--pool", &pool_name, "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success());
    let d = ddt_learn::dataset::file::read_dataset(&out).unwrap();
    let answered: HashSet<i64> = Store::open(&db, StoreLimits::default())
        .await
        .unwrap()
        .answers(Some(id))
        .await
        .unwrap()
        .iter()
        .map(|a| a.pair)
        .collect();
    assert_eq!(d.pairs.len(), answered.len());
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_under_load_loses_no_acknowledged_answer_and_doubles_none() {
    let dir = temp_dir("sqlite-db");
    let db = dir.join("labels.sqlite");
    kill_mid_load("killed", db.to_str().unwrap()).await;
    if let Some(server) = std::env::var("DDT_TEST_POSTGRES")
        .ok()
        .filter(|s| !s.is_empty())
    {
        kill_mid_load("killed_pg", &server).await;
    }
}

//! A pool that grows (`POST /api/pools/{id}/pairs`, the RLHF loop's rounds): the new pairs
//! follow the old ones for the same annotators, their clips are the batch's, the same file
//! twice adds nothing, the batches and their answers survive a restart, and a batch that cannot
//! follow the pool is refused with nothing changed (SQLite; PostgreSQL with the test command).
#![allow(missing_docs, clippy::unwrap_used)]

mod common;

use std::path::Path;

use common::*;
use ddt_learn::dataset::file::{dataset_bytes, parse_dataset};
use ddt_learn::dataset::{ObservationData, PreferenceDataset};
use ddt_service::client::AdminClient;
use serde_json::json;

/// [`pool_of`] with every observation moved by `shift`: clips no other batch has.
fn shifted(n: usize, shift: f32) -> PreferenceDataset {
    let mut d = pool_of(n);
    if let ObservationData::F32(v) = &mut d.observations.data {
        v.iter_mut().for_each(|x| *x += shift);
    }
    d
}

fn bytes(d: &PreferenceDataset) -> Vec<u8> {
    dataset_bytes(Path::new("batch.safetensors"), d).unwrap()
}

/// Answers every pair `token` is handed ("left"); returns the pairs.
async fn answer_all(c: &Client, token: &str, tag: &str) -> Vec<usize> {
    let mut all = Vec::new();
    loop {
        let (_, next) = c.next(token, 8).await;
        let pairs: Vec<usize> = next["pairs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p["pair"].as_u64().unwrap() as usize)
            .collect();
        if pairs.is_empty() {
            return all;
        }
        for p in pairs {
            let body = json!({ "client_id": format!("{tag}-{p}"), "pair": p, "answer": "left",
                               "shown_swapped": false, "took_ms": 5 });
            assert_eq!(c.answer(token, body).await.0, 201);
            all.push(p);
        }
    }
}

#[tokio::test]
async fn a_pool_grows_by_batches_for_the_same_people() {
    let dir = temp_dir("batches");
    let db = fresh_db(&dir, "batches").await;
    let (running, c) = serve(config(&dir, &db)).await;
    let first = pool_of(10);
    let (_, pool) = c.upload("name=grows", bytes(&first)).await;
    let id = pool["id"].as_i64().unwrap();
    let ada = c.annotator(id, "ada").await;
    let old = answer_all(&c, &ada, "a").await;
    assert_eq!(old.len(), first.pairs.len());

    let admin = AdminClient::new(&c.base, &c.admin).unwrap();
    let batch = shifted(12, 10.0);
    let b = admin.add_pairs(id, bytes(&batch)).await.unwrap();
    assert!(b.added);
    assert_eq!(
        (b.first_pair, b.pairs),
        (first.pairs.len(), batch.pairs.len())
    );
    assert_eq!(b.pool.pairs, first.pairs.len() + batch.pairs.len());
    assert_eq!(b.pool.to_label, b.pool.pairs);
    // The same file again: nothing added, the same numbers.
    let again = admin.add_pairs(id, bytes(&batch)).await.unwrap();
    assert!(!again.added);
    assert_eq!(
        (again.first_pair, again.pool.pairs),
        (b.first_pair, b.pool.pairs)
    );

    // Ada's tab finds the new pairs, and their clips are the batch's.
    let (_, next) = c.next(&ada, 3).await;
    let handed: Vec<usize> = next["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["pair"].as_u64().unwrap() as usize)
        .collect();
    assert_eq!(handed.len(), 3);
    assert!(handed.iter().all(|&p| p >= b.first_pair), "{handed:?}");
    let ids: Vec<String> = handed.iter().map(usize::to_string).collect();
    let file = c
        .http
        .get(c.url(&format!("/api/pairs?ids={}", ids.join(","))))
        .bearer_auth(&ada)
        .send()
        .await
        .unwrap()
        .bytes()
        .await
        .unwrap();
    let clips = parse_dataset(Path::new("pairs"), &file).unwrap();
    let want = &batch.pairs[handed[0] - b.first_pair];
    let (mut got_a, mut want_a) = (Vec::new(), Vec::new());
    clips.extend_snippet(clips.pairs[0].a, &mut got_a);
    batch.extend_snippet(want.a, &mut want_a);
    assert_eq!(got_a, want_a);

    let new = answer_all(&c, &ada, "b").await;
    assert_eq!(new.len(), batch.pairs.len());
    let stats = admin.stats(id).await.unwrap();
    let per: Vec<(usize, usize, usize)> = stats
        .batches
        .iter()
        .map(|s| (s.first_pair, s.pairs, s.complete))
        .collect();
    assert_eq!(
        per,
        vec![
            (0, first.pairs.len(), first.pairs.len()),
            (b.first_pair, batch.pairs.len(), batch.pairs.len())
        ]
    );
    running.stop().await.unwrap();

    // After a restart: the grown pool, its batches, nothing handed out twice.
    let (running, c) = serve(config(&dir, &db)).await;
    let admin = AdminClient::new(&c.base, &c.admin).unwrap();
    let stats = admin.stats(id).await.unwrap();
    assert_eq!(stats.batches.len(), 2);
    assert_eq!(stats.pool.pairs, b.pool.pairs);
    assert_eq!(stats.answers, b.pool.pairs);
    assert!(c.next(&ada, 8).await.1["pairs"]
        .as_array()
        .unwrap()
        .is_empty());
    let export = admin.export(id).await.unwrap();
    let d = parse_dataset(Path::new("export"), &export).unwrap();
    let sources = d.meta.extra["labelling"]["source_pairs"]
        .as_array()
        .unwrap()
        .len();
    assert_eq!(sources, b.pool.pairs);
    running.stop().await.unwrap();
}

#[tokio::test]
async fn a_batch_that_cannot_follow_the_pool_is_refused_and_nothing_changes() {
    let dir = temp_dir("batches-bad");
    let db = fresh_db(&dir, "batches_bad").await;
    let (running, c) = serve(config(&dir, &db)).await;
    let (_, pool) = c.upload("name=kept", pool_bytes_of(10)).await;
    let id = pool["id"].as_i64().unwrap();
    let admin = AdminClient::new(&c.base, &c.admin).unwrap();
    let mut other = shifted(8, 1.0);
    other.meta.environment = "cartpole".into();
    let mut renamed = shifted(8, 2.0);
    renamed.meta.feature_names[0] = "y0".into();
    let mut empty = shifted(8, 3.0);
    empty.pairs.clear();
    for (d, says) in [
        (
            other,
            "metadata.environment: expected \"tiny\" (the pool's)",
        ),
        (renamed, "metadata.feature_names"),
        (empty, "pairs: expected at least one pair"),
    ] {
        let err = admin
            .add_pairs(id, bytes(&d))
            .await
            .unwrap_err()
            .to_string();
        assert!(err.contains("400") && err.contains(says), "{err}");
    }
    let err = admin
        .add_pairs(id, b"not a dataset".to_vec())
        .await
        .unwrap_err()
        .to_string();
    assert!(err.contains("422"), "{err}");
    let err = admin
        .add_pairs(id + 7, bytes(&shifted(8, 4.0)))
        .await
        .unwrap_err()
        .to_string();
    assert!(err.contains("404") && err.contains("no pool"), "{err}");
    let stranger = AdminClient::new(&c.base, "ddt_admin_wrong").unwrap();
    let err = stranger
        .add_pairs(id, bytes(&shifted(8, 5.0)))
        .await
        .unwrap_err()
        .to_string();
    assert!(err.contains("401"), "{err}");
    let stats = admin.stats(id).await.unwrap();
    let before = pool["pairs"].as_u64().unwrap() as usize;
    assert_eq!((stats.pool.pairs, stats.batches.len()), (before, 1));
    // Each file under the limit (1 MiB here), the grown pool over it.
    let half = |shift: f32| {
        let mut d = shifted(30, shift);
        while bytes(&d).len() <= 500_000 {
            d = ddt_learn::rlhf::labels::concatenated(&d, &d).unwrap();
        }
        d
    };
    let big = admin
        .create_pool("big", 1, bytes(&half(6.0)))
        .await
        .unwrap();
    let err = admin
        .add_pairs(big.id, bytes(&half(7.0)))
        .await
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("413") && err.contains("1048576 bytes"),
        "{err}"
    );
    assert_eq!(admin.stats(big.id).await.unwrap().batches.len(), 1);
    // A service that is not there: named.
    let gone = AdminClient::new("http://127.0.0.1:9", &c.admin).unwrap();
    let err = gone.pools().await.unwrap_err().to_string();
    assert!(
        err.contains("http://127.0.0.1:9/api/pools") && err.contains("no answer"),
        "{err}"
    );
    running.stop().await.unwrap();
}

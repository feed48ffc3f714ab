//! The API end to end on a real database (SQLite here; PostgreSQL when the test command sets
//! `DDT_TEST_POSTGRES`): a pool labelled by three people with overlap 2, agreement against a
//! hand count, the export, retries and restarts, who may do what, and bad input refused with
//! nothing written.
#![allow(missing_docs, clippy::unwrap_used)]

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::*;
use ddt_learn::dataset::file::parse_dataset;
use serde_json::json;

/// An annotator's token and which pairs they answer against the true returns.
type Labeller = (String, fn(usize) -> bool);

/// Each annotator answers every pair handed out, following the true returns except where
/// `flip(pair)` says; returns (annotator, pair, label) of every answer.
async fn label_all(
    c: &Client,
    who: &[Labeller],
    pool: &ddt_learn::dataset::PreferenceDataset,
) -> Vec<(usize, usize, f32)> {
    let mut given = Vec::new();
    for (k, (token, flip)) in who.iter().enumerate() {
        let mut n = 0;
        loop {
            let (s, next) = c.next(token, 4).await;
            assert_eq!(s, 200, "{next}");
            let pairs: Vec<usize> = next["pairs"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p["pair"].as_u64().unwrap() as usize)
                .collect();
            if pairs.is_empty() {
                break;
            }
            for p in pairs {
                let r = &pool.pairs[p];
                let b_better = pool.snippets[r.b].true_return > pool.snippets[r.a].true_return;
                let b_better = b_better != flip(p);
                let swapped = (p + k) % 2 == 0;
                // b on the left (swapped) and b better: press left.
                let answer = if b_better == swapped { "left" } else { "right" };
                let body = json!({ "client_id": format!("c{k}-{p}"), "pair": p, "answer": answer,
                                   "shown_swapped": swapped, "took_ms": 900 + n });
                let (s, ack) = c.answer(token, body).await;
                assert_eq!(s, 201, "{ack}");
                given.push((k, p, if b_better { 1.0 } else { 0.0 }));
                n += 1;
            }
        }
    }
    given
}

fn cohen(x: &[usize], y: &[usize]) -> f64 {
    let n = x.len() as f64;
    let observed = x.iter().zip(y).filter(|(a, b)| a == b).count() as f64 / n;
    let share = |v: &[usize], c: usize| v.iter().filter(|&&a| a == c).count() as f64 / n;
    let chance: f64 = (0..3).map(|c| share(x, c) * share(y, c)).sum();
    (observed - chance) / (1.0 - chance)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_people_label_a_pool_twice_over_and_the_export_holds_the_majority() {
    let dir = temp_dir("team");
    let db = fresh_db(&dir, "team").await;
    let (running, c) = serve(config(&dir, &db)).await;
    let (s, health) = c.admin_get("/api/health").await;
    assert_eq!(
        (s, health["database"].as_str()),
        (200, Some(db.backend.name()))
    );
    let (s, pool) = c.upload("name=tiny&overlap=2&seed=3", pool_bytes()).await;
    assert_eq!(s, 201, "{pool}");
    let id = pool["id"].as_i64().unwrap();
    let data = common::pool();
    assert_eq!(pool["pairs"].as_u64(), Some(data.pairs.len() as u64));
    let who: Vec<Labeller> = vec![
        (c.annotator(id, "ada").await, |_| false),
        (c.annotator(id, "bo").await, |p| p % 5 == 0),
        (c.annotator(id, "cy").await, |p| p % 3 == 0),
    ];
    let given = label_all(&c, &who, &data).await;
    // Overlap 2: every pair twice, never twice by one person.
    assert_eq!(given.len(), 2 * data.pairs.len());
    let mut by_pair = BTreeMap::<usize, Vec<(usize, f32)>>::new();
    for &(k, p, l) in &given {
        by_pair.entry(p).or_default().push((k, l));
    }
    assert!(by_pair.values().all(|v| v.len() == 2 && v[0].0 != v[1].0));
    assert_eq!(stored_answers(&db).await, given.len() as i64);

    let (s, stats) = c.admin_get(&format!("/api/pools/{id}/stats")).await;
    assert_eq!(s, 200, "{stats}");
    assert_eq!(stats["answers"].as_u64(), Some(given.len() as u64));
    assert_eq!(
        stats["pairs_complete"].as_u64(),
        Some(data.pairs.len() as u64)
    );
    // Cohen's kappa of each two people, counted here from the answers given.
    let names = ["ada", "bo", "cy"];
    for row in stats["cohen"].as_array().unwrap() {
        let (a, b) = (row["a"].as_str().unwrap(), row["b"].as_str().unwrap());
        let (ka, kb) = (
            names.iter().position(|n| *n == a).unwrap(),
            names.iter().position(|n| *n == b).unwrap(),
        );
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for v in by_pair.values() {
            let find = |k| {
                v.iter()
                    .find(|(w, _)| *w == k)
                    .map(|(_, l)| if *l > 0.5 { 2 } else { 0 })
            };
            if let (Some(p), Some(q)) = (find(ka), find(kb)) {
                x.push(p);
                y.push(q);
            }
        }
        assert_eq!(row["shared"].as_u64(), Some(x.len() as u64));
        let k = row["kappa"].as_f64().unwrap();
        assert!(
            (k - cohen(&x, &y)).abs() < 1e-12,
            "{a}-{b}: {k} vs {}",
            cohen(&x, &y)
        );
    }
    assert_eq!(
        stats["fleiss"]["pairs"].as_u64(),
        Some(data.pairs.len() as u64)
    );

    // The export: one pair per pool pair, the majority (a tie between two people is 0.5).
    let bytes = c
        .http
        .get(c.url(&format!("/api/pools/{id}/export")))
        .bearer_auth(&c.admin)
        .send()
        .await
        .unwrap()
        .bytes()
        .await
        .unwrap();
    let export = parse_dataset(Path::new("export"), &bytes).unwrap();
    assert_eq!(export.pairs.len(), data.pairs.len());
    let labelling = &export.meta.extra["labelling"];
    let source: Vec<usize> = serde_json::from_value(labelling["source_pairs"].clone()).unwrap();
    for (r, p) in export.pairs.iter().zip(&source) {
        let v = &by_pair[p];
        let expected = if v[0].1 == v[1].1 { v[0].1 } else { 0.5 };
        assert_eq!(r.label, expected, "pool pair {p}");
        assert_eq!(
            r.split == ddt_learn::dataset::Split::Validation,
            (p + 1) % 5 == 0
        );
    }
    let listed = export.meta.extra["service"]["answers"].as_array().unwrap();
    assert_eq!(listed.len(), given.len());

    // The live tree (every 20 answers, in the background): it catches up with the answers.
    let stats = wait_for_tree(&c, id, given.len()).await;
    let info = &stats["tree"];
    assert!(info["version"].as_u64().unwrap() >= 2, "{info}");
    let agreement = info["validation_agreement"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&agreement), "{info}");
    let (s, tree) = c.admin_get(&format!("/api/pools/{id}/tree")).await;
    assert_eq!(s, 200);
    let tree = ddt_core::RewardTree::from_json(&tree.to_string()).unwrap();
    assert_eq!(tree.input_len(), 3);
    running.stop().await.unwrap();
}

/// Polls the stats until the live tree was trained on at least `answers - 19` answers (the
/// last retraining comes after every 20) and none is training.
async fn wait_for_tree(c: &Client, pool: i64, answers: usize) -> serde_json::Value {
    for _ in 0..600 {
        let (_, stats) = c.admin_get(&format!("/api/pools/{pool}/stats")).await;
        let on = stats["tree"]["answers"].as_u64().unwrap_or(0) as usize;
        if on + 20 > answers && !stats["training"].as_bool().unwrap_or(true) {
            assert!(stats["tree_error"].is_null(), "{stats}");
            return stats;
        }
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
    panic!("no live tree on {answers} answers within 30 s");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_uncertain_rule_hands_out_the_live_trees_least_sure_pairs_first() {
    let dir = temp_dir("uncertain");
    let db = fresh_db(&dir, "uncertain").await;
    let (running, c) = serve(config(&dir, &db)).await;
    let (s, pool) = c.upload("name=u&rule=uncertain&seed=2", pool_bytes()).await;
    assert_eq!(s, 201, "{pool}");
    let id = pool["id"].as_i64().unwrap();
    let data = common::pool();
    let ada = c.annotator(id, "ada").await;
    let mut given = Vec::new();
    while given.len() < 20 {
        let (_, next) = c.next(&ada, 1).await;
        let p = next["pairs"][0]["pair"].as_u64().unwrap() as usize;
        let r = &data.pairs[p];
        let b = data.snippets[r.b].true_return > data.snippets[r.a].true_return;
        let body = json!({ "client_id": format!("u{p}"), "pair": p, "answer": if b { "right" } else { "left" }, "shown_swapped": false, "took_ms": 1 });
        assert_eq!(c.answer(&ada, body).await.0, 201);
        given.push(p);
    }
    wait_for_tree(&c, id, 20).await;
    let (_, tree) = c.admin_get(&format!("/api/pools/{id}/tree")).await;
    let tree = ddt_core::RewardTree::from_json(&tree.to_string()).unwrap();
    // A second person gets the tree's least sure open pairs first (overlap 1: ada's are done).
    let order = ddt_service::live_tree::most_uncertain_first(
        &tree,
        &data,
        &(0..data.pairs.len()).collect::<Vec<_>>(),
    )
    .unwrap();
    let open: Vec<usize> = order
        .iter()
        .copied()
        .filter(|p| !given.contains(p))
        .collect();
    let bo = c.annotator(id, "bo").await;
    let (_, next) = c.next(&bo, 5).await;
    let got: Vec<usize> = next["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["pair"].as_u64().unwrap() as usize)
        .collect();
    assert_eq!(got, open[..5].to_vec());
    // ada's next pairs: the least sure ones neither had.
    let (_, next) = c.next(&ada, 3).await;
    let got: Vec<usize> = next["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["pair"].as_u64().unwrap() as usize)
        .collect();
    assert_eq!(got, open[5..8].to_vec());
    assert_eq!(c.upload("name=v&rule=hardest", pool_bytes()).await.0, 400);
    running.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_retried_answer_is_stored_once_across_restarts() {
    let dir = temp_dir("retry");
    let db = fresh_db(&dir, "retry").await;
    let (running, c) = serve(config(&dir, &db)).await;
    let (_, pool) = c.upload("name=tiny", pool_bytes()).await;
    let token = c.annotator(pool["id"].as_i64().unwrap(), "ada").await;
    let (_, next) = c.next(&token, 2).await;
    let held: Vec<u64> = next["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["pair"].as_u64().unwrap())
        .collect();
    assert_eq!(held.len(), 2);
    let body = json!({ "client_id": "x-1", "pair": held[0], "answer": "equal", "shown_swapped": false, "took_ms": 5 });
    assert_eq!(c.answer(&token, body.clone()).await.0, 201);
    let (s, ack) = c.answer(&token, body.clone()).await;
    assert_eq!((s, ack["duplicate"].as_bool()), (200, Some(true)));
    // The same client id for another answer is refused.
    let other = json!({ "client_id": "x-1", "pair": held[0], "answer": "left", "shown_swapped": false, "took_ms": 5 });
    assert_eq!(c.answer(&token, other).await.0, 409);
    // ... and so is the same answer shown the other way round (its label would differ).
    let flipped = json!({ "client_id": "x-1", "pair": held[0], "answer": "equal", "shown_swapped": true, "took_ms": 5 });
    let (s, said) = c.answer(&token, flipped).await;
    assert_eq!(s, 409, "{said}");
    // Another id for a pair answered already: refused.
    let again = json!({ "client_id": "x-2", "pair": held[0], "answer": "left", "shown_swapped": false, "took_ms": 5 });
    assert_eq!(c.answer(&token, again).await.0, 409);
    running.stop().await.unwrap();

    let (running, c) = serve(config(&dir, &db)).await;
    let (s, ack) = c.answer(&token, body).await;
    assert_eq!((s, ack["duplicate"].as_bool()), (200, Some(true)), "{ack}");
    // The lease on the second pair held across the restart; the first is answered.
    let (_, next) = c.next(&token, 1).await;
    assert_eq!(next["pairs"][0]["pair"].as_u64(), Some(held[1]));
    assert_eq!(next["answered"].as_u64(), Some(1));
    assert_eq!(stored_answers(&db).await, 1);
    running.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn only_the_right_token_does_anything() {
    let dir = temp_dir("auth");
    let db = fresh_db(&dir, "auth").await;
    let (running, c) = serve(config(&dir, &db)).await;
    let (_, pool) = c.upload("name=one", pool_bytes()).await;
    let (_, pool2) = c.upload("name=two", pool_bytes()).await;
    let (id, id2) = (pool["id"].as_i64().unwrap(), pool2["id"].as_i64().unwrap());
    let ada = c.annotator(id, "ada").await;
    let bo = c.annotator(id2, "bo").await;
    let get = |path: &str, token: Option<&str>| {
        let mut r = c.http.get(c.url(path));
        if let Some(t) = token {
            r = r.bearer_auth(t);
        }
        r.send()
    };
    // No token, a wrong one, an annotator on an admin route.
    assert_eq!(get("/api/pools", None).await.unwrap().status(), 401);
    assert_eq!(
        get("/api/pools", Some("ddt_admin_00"))
            .await
            .unwrap()
            .status(),
        401
    );
    assert_eq!(get("/api/pools", Some(&ada)).await.unwrap().status(), 401);
    assert_eq!(
        get("/api/next", Some("ddt_a_1_ffff"))
            .await
            .unwrap()
            .status(),
        401
    );
    assert_eq!(
        get("/api/next", Some(&c.admin)).await.unwrap().status(),
        401
    );
    // bo's pair is not ada's to answer, nor to see; ada cannot write to bo's pool.
    let (_, next) = c.next(&bo, 1).await;
    let bos = next["pairs"][0]["pair"].as_u64().unwrap();
    let (_, mine) = c.next(&ada, 1).await;
    let adas = mine["pairs"][0]["pair"].as_u64().unwrap();
    let not_handed = (0..39).find(|p| *p != adas).unwrap();
    let body = |p: u64, pool: Option<i64>| json!({ "client_id": format!("a{p}"), "pair": p, "answer": "left", "shown_swapped": false, "took_ms": 1, "pool": pool });
    let (s, e) = c.answer(&ada, body(not_handed, None)).await;
    assert_eq!(s, 403, "{e}");
    assert!(e["error"].as_str().unwrap().contains("not handed"));
    assert_eq!(c.answer(&ada, body(adas, Some(id2))).await.0, 403);
    let r = get(&format!("/api/pairs?ids={bos}"), Some(&ada))
        .await
        .unwrap();
    assert_eq!(r.status(), if bos == adas { 200 } else { 403 });
    assert_eq!(stored_answers(&db).await, 0);
    // The pairs file holds exactly the pairs asked for.
    let r = get(&format!("/api/pairs?ids={adas}"), Some(&ada))
        .await
        .unwrap();
    let d = parse_dataset(Path::new("pairs"), &r.bytes().await.unwrap()).unwrap();
    assert_eq!(d.pairs.len(), 1);
    assert_eq!(d.meta.extra["source_pairs"], json!([adas]));

    // Invites: used twice, revoked, expired.
    let invite = |name: &str, expires: Option<f64>| {
        c.http
            .post(c.url(&format!("/api/pools/{id}/invites")))
            .bearer_auth(&c.admin)
            .json(&json!({ "name": name, "expires_in_s": expires }))
            .send()
    };
    let join = |inv: serde_json::Value| {
        c.http
            .post(c.url("/api/join"))
            .json(&json!({ "invite": inv }))
            .send()
    };
    let (_, inv) = parts(invite("cy", None).await.unwrap()).await;
    assert_eq!(join(inv["invite"].clone()).await.unwrap().status(), 201);
    let (s, e) = parts(join(inv["invite"].clone()).await.unwrap()).await;
    assert_eq!(s, 403);
    assert!(e["error"].as_str().unwrap().contains("used already"), "{e}");
    assert_eq!(
        parts(invite("cy", None).await.unwrap()).await.0,
        409,
        "one invite per name"
    );
    let (_, inv) = parts(invite("dee", Some(1.0)).await.unwrap()).await;
    tokio::time::sleep(std::time::Duration::from_millis(1100)).await;
    let (s, e) = parts(join(inv["invite"].clone()).await.unwrap()).await;
    assert_eq!(s, 403);
    assert!(e["error"].as_str().unwrap().contains("expired"), "{e}");
    // Revoking ada's invite stops her token.
    let ada_invite = 1;
    let r = c
        .http
        .delete(c.url(&format!("/api/invites/{ada_invite}")))
        .bearer_auth(&c.admin)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let (s, e) = c.next(&ada, 1).await;
    assert_eq!(s, 403);
    assert!(e["error"].as_str().unwrap().contains("revoked"), "{e}");

    // Cross-origin: refused unless allowed.
    let from = |origin: &str| {
        c.http
            .get(c.url("/api/health"))
            .header("Origin", origin)
            .send()
    };
    assert_eq!(from("http://evil.example").await.unwrap().status(), 403);
    let ok = from("http://allowed.example").await.unwrap();
    assert_eq!(ok.status(), 200);
    assert_eq!(
        ok.headers()
            .get("access-control-allow-origin")
            .and_then(|v| v.to_str().ok()),
        Some("http://allowed.example")
    );
    running.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_refused_with_a_reason_and_nothing_written() {
    let dir = temp_dir("bad");
    let db = fresh_db(&dir, "bad").await;
    let mut cfg = config(&dir, &db);
    cfg.max_pool_bytes = 64 * 1024;
    let (running, c) = serve(cfg).await;
    // Pool uploads: over the limit, not a dataset file, a name with path characters.
    let (s, e) = c.upload("name=big", vec![0u8; 64 * 1024 + 1]).await;
    assert_eq!(s, 413);
    assert!(e["error"].as_str().unwrap().contains("65536 bytes"), "{e}");
    let mut broken = pool_bytes();
    broken.truncate(broken.len() - 10);
    let (s, e) = c.upload("name=broken", broken).await;
    assert_eq!(s, 422, "{e}");
    assert!(
        e["error"].as_str().unwrap().starts_with("broken:"),
        "names the upload: {e}"
    );
    let (s, e) = c.upload("name=..%2Fetc", pool_bytes()).await;
    assert_eq!(s, 400);
    assert!(
        e["error"].as_str().unwrap().contains("no path characters"),
        "{e}"
    );
    assert_eq!(c.upload("name=x&overlap=0", pool_bytes()).await.0, 400);
    assert_eq!(c.upload("name=x&color=red", pool_bytes()).await.0, 400);
    let (_, pools) = c.admin_get("/api/pools").await;
    assert_eq!(pools.as_array().unwrap().len(), 0, "nothing stored");

    let (_, pool) = c.upload("name=tiny", pool_bytes()).await;
    let token = c.annotator(pool["id"].as_i64().unwrap(), "ada").await;
    let (_, next) = c.next(&token, 1).await;
    let p = next["pairs"][0]["pair"].as_u64().unwrap();
    let raw = |body: Vec<u8>| {
        c.http
            .post(c.url("/api/answers"))
            .bearer_auth(&token)
            .header("content-type", "application/json")
            .body(body)
            .send()
    };
    let (s, e) = parts(raw(vec![b' '; 16 * 1024 + 1]).await.unwrap()).await;
    assert_eq!(s, 413);
    assert!(e["error"].as_str().unwrap().contains("16384 bytes"), "{e}");
    let (s, e) = parts(raw(b"{\"client_id\": ".to_vec()).await.unwrap()).await;
    assert_eq!(s, 400, "{e}");
    let good = json!({ "client_id": "b1", "pair": p, "answer": "left", "shown_swapped": false, "took_ms": 3 });
    let with = |k: &str, v: serde_json::Value| {
        let mut b = good.clone();
        b[k] = v;
        b
    };
    for (body, says) in [
        (with("colour", json!("red")), "unknown field `colour`"),
        (with("answer", json!("up")), "left, right, equal or skip"),
        (with("pair", json!(40)), "a pair of pool"),
        (with("pair", json!(-1)), "a pair of pool"),
        (with("client_id", json!("a b")), "client_id"),
        (with("took_ms", json!(-5)), "took_ms"),
    ] {
        let (s, e) = c.answer(&token, body.clone()).await;
        assert_eq!(s, 400, "{body}: {e}");
        assert!(e["error"].as_str().unwrap().contains(says), "{body}: {e}");
    }
    let (s, _) = c.next(&token, 0).await;
    assert_eq!(s, 400);
    assert_eq!(stored_answers(&db).await, 0);
    assert_eq!(c.answer(&token, good).await.0, 201);
    assert_eq!(stored_answers(&db).await, 1);
    running.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_database_acknowledges_nothing_and_the_answer_can_be_sent_again() {
    if postgres().is_some() {
        return; // the cap is SQLite's (max_page_count); this run tests PostgreSQL
    }
    let dir = temp_dir("full");
    let db = fresh_db(&dir, "full").await;
    let (running, c) = serve(config(&dir, &db)).await;
    let (_, pool) = c.upload("name=big&overlap=1", pool_bytes_of(400)).await;
    let id = pool["id"].as_i64().unwrap();
    // Six people hold 64 pairs each before the cap: after it, only answers need room.
    let mut held = Vec::new();
    for k in 0..6 {
        let token = c.annotator(id, &format!("p{k}")).await;
        let (_, next) = c.next(&token, 64).await;
        for p in next["pairs"].as_array().unwrap() {
            held.push((token.clone(), p["pair"].as_u64().unwrap()));
        }
    }
    let pairs = pool["pairs"].as_u64().unwrap() as usize;
    assert_eq!(held.len(), pairs.min(6 * 64));
    running.stop().await.unwrap();
    let pages = {
        let store = ddt_service::store::Store::open(&db, Default::default())
            .await
            .unwrap();
        let n = store.page_count().await.unwrap();
        store.close().await;
        n
    };
    // Capped at its size now: the pages more answers need cannot be had, as on a full disk.
    let mut cfg = config(&dir, &db);
    cfg.limits.max_pages = Some(pages);
    let (running, c) = serve(cfg).await;
    let (mut acked, mut refused) = (0, None);
    for (k, (token, p)) in held.iter().enumerate() {
        let body = json!({ "client_id": format!("f{k}"), "pair": p, "answer": "right", "shown_swapped": false, "took_ms": 7 });
        let (s, e) = c.answer(token, body.clone()).await;
        if s == 503 {
            assert!(e["error"].as_str().unwrap().contains("full"), "{e}");
            refused = Some((token.clone(), body));
            break;
        }
        assert_eq!(s, 201, "{e}");
        acked += 1;
    }
    let (token, body) = refused.expect("the capped database refused an answer");
    assert!(acked > 0);
    // The refused answer was not taken: sending it again is refused the same way.
    assert_eq!(c.answer(&token, body.clone()).await.0, 503);
    running.stop().await.unwrap();
    assert_eq!(
        stored_answers(&db).await,
        acked,
        "acknowledged: stored; refused: not"
    );
    // Room again: the client's kept answer goes in, once.
    let (running, c) = serve(config(&dir, &db)).await;
    assert_eq!(c.answer(&token, body.clone()).await.0, 201);
    assert_eq!(c.answer(&token, body).await.0, 200);
    assert_eq!(stored_answers(&db).await, acked + 1);
    running.stop().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn validation_pairs_are_not_handed_out() {
    let dir = temp_dir("split");
    let db = fresh_db(&dir, "split").await;
    let (running, c) = serve(config(&dir, &db)).await;
    let mut data = common::pool();
    for (k, p) in data.pairs.iter_mut().enumerate() {
        if k % 4 == 0 {
            p.split = ddt_learn::dataset::Split::Validation;
        }
    }
    let bytes = ddt_learn::dataset::file::dataset_bytes(Path::new("split"), &data).unwrap();
    let (_, pool) = c.upload("name=split", bytes).await;
    let train = data.pair_indices(ddt_learn::dataset::Split::Train).len();
    assert_eq!(pool["to_label"].as_u64(), Some(train as u64));
    let token = c.annotator(pool["id"].as_i64().unwrap(), "ada").await;
    let (_, next) = c.next(&token, 64).await;
    let pairs: Vec<u64> = next["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["pair"].as_u64().unwrap())
        .collect();
    assert_eq!(pairs.len(), train);
    assert!(pairs
        .iter()
        .all(|&p| data.pairs[p as usize].split == ddt_learn::dataset::Split::Train));
    let body = json!({ "client_id": "v0", "pair": 0, "answer": "left", "shown_swapped": false, "took_ms": 1 });
    assert_eq!(c.answer(&token, body).await.0, 403);
    running.stop().await.unwrap();
}

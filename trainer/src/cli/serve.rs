//! `ddt-train serve`: the label service, its export and its load benchmark.

use anyhow::{bail, Context, Result};

use ddt_service::load::{drive, join_annotators, LoadLimits};
use ddt_service::server::{start, ServeConfig};
use ddt_service::service::{ExportLabels, Service, ServiceSettings};
use ddt_service::store::{DbLocation, Store, StoreLimits};

use super::serve_args::*;

fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")
}

fn config(a: &ServeRunArgs) -> Result<ServeConfig> {
    if !(1.0..=30.0 * 86_400.0).contains(&a.lease) {
        bail!("--lease: expected 1 s to 30 days, found {}", a.lease);
    }
    if !(a.invite_days > 0.0 && a.invite_days <= 365.0) {
        bail!(
            "--invite-days: expected more than 0 and at most 365, found {}",
            a.invite_days
        );
    }
    let www = a.www.join("index.html").exists().then(|| a.www.clone());
    if www.is_none() {
        eprintln!(
            "note: {} has no index.html: serving the API only (build the explorer with \
             `cd www && trunk build --release`)",
            a.www.display()
        );
    }
    Ok(ServeConfig {
        addr: a.addr,
        db: DbLocation::parse(&a.db)?,
        admin_token_file: a.admin_token_file.clone(),
        www,
        allow_origins: a.allow_origins.clone(),
        settings: ServiceSettings {
            overlap: a.overlap,
            retrain_every: a.retrain_every,
            lease_ms: (a.lease * 1000.0) as i64,
            invite_ms: (a.invite_days * 86_400_000.0) as i64,
            public_url: a.public_url.clone().unwrap_or_default(),
        },
        max_pool_bytes: a.max_pool_mb << 20,
        limits: StoreLimits {
            max_pages: a.max_db_mb.map(|mb| mb * 256),
        },
    })
}

fn serve(a: &ServeRunArgs) -> Result<()> {
    let config = config(a)?;
    let db = config.db.clone();
    runtime()?.block_on(async move {
        let running = start(config).await?;
        if let Some(token) = &running.new_admin_token {
            match &a.admin_token_file {
                Some(f) => eprintln!("admin token written to {} (mode 0600)", f.display()),
                None => eprintln!("admin token (shown once, not stored): {token}"),
            }
        }
        println!(
            "listening on http://{} ({} {})",
            running.addr,
            db.backend.name(),
            db.sqlite_path().map_or_else(
                || ddt_service::store::redact(&db.url),
                |p| p.display().to_string()
            )
        );
        running.until_signal().await?;
        Ok(())
    })
}

fn export(db: &str, pool: &str, labels: LabelsArg, out: &std::path::Path) -> Result<()> {
    let db = DbLocation::parse(db)?;
    runtime()?.block_on(async move {
        let store = Store::open(&db, StoreLimits::default()).await?;
        let settings = ServiceSettings {
            overlap: 1,
            retrain_every: 0,
            lease_ms: 600_000,
            invite_ms: 86_400_000,
            public_url: String::new(),
        };
        let service = Service::start(store, None, settings).await?;
        let id = service
            .pools()
            .iter()
            .find(|p| p.name == pool || p.id.to_string() == pool)
            .map(|p| p.id)
            .with_context(|| format!("--pool: no pool named {pool:?} (or with that id)"))?;
        let labels = match labels {
            LabelsArg::Majority => ExportLabels::Majority,
            LabelsArg::Mean => ExportLabels::Mean,
        };
        let bytes = service.export(id, labels).await?;
        ddt_core::io::write_atomic(out, &bytes)
            .with_context(|| format!("writing {}", out.display()))?;
        let stats = service.stats(id).await?;
        println!(
            "wrote {} ({} pool pairs from {} answers by {} annotators)",
            out.display(),
            stats.pairs_answered,
            stats.answers,
            stats.annotators.len()
        );
        service.store.close().await;
        Ok(())
    })
}

fn bench(a: &ServeBenchArgs) -> Result<()> {
    let file = std::fs::read(&a.pool).with_context(|| format!("reading {}", a.pool.display()))?;
    // The pairs the service hands out: the pool's training pairs.
    let pairs = ddt_learn::dataset::file::parse_dataset(&a.pool, &file)?
        .pair_indices(ddt_learn::dataset::Split::Train)
        .len();
    if !(1..=64).contains(&a.annotators) {
        bail!(
            "--annotators: expected 1 to 64 (the overlap is the number of annotators), found {}",
            a.annotators
        );
    }
    let dir = std::env::temp_dir().join(format!("ddt-serve-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let db = match &a.db {
        Some(url) => DbLocation::parse(url)?,
        None => DbLocation::parse(&dir.join("labels.sqlite").display().to_string())?,
    };
    let max_answers = a.max_answers.unwrap_or(pairs * a.annotators);
    let report = runtime()?.block_on(async {
        let running = start(ServeConfig {
            addr: std::net::SocketAddr::from(([127, 0, 0, 1], 0)),
            db: db.clone(),
            admin_token_file: None,
            www: None,
            allow_origins: Vec::new(),
            settings: ServiceSettings {
                overlap: a.annotators,
                retrain_every: a.retrain_every,
                lease_ms: 600_000,
                invite_ms: 86_400_000,
                public_url: String::new(),
            },
            max_pool_bytes: 1 << 30,
            limits: StoreLimits::default(),
        })
        .await?;
        let base = format!("http://{}", running.addr);
        let admin = running.new_admin_token.clone().context("no admin token")?;
        let http = reqwest::Client::new();
        let name = format!("bench-{}", ddt_service::clock::now_ms());
        let r = http
            .post(format!("{base}/api/pools?name={name}"))
            .bearer_auth(&admin)
            .body(file)
            .send()
            .await?;
        let pool: serde_json::Value = r.json().await?;
        let id = pool["id"]
            .as_i64()
            .with_context(|| format!("uploading the pool: {pool}"))?;
        let people = join_annotators(&http, &base, &admin, id, a.annotators, "bench").await?;
        let outcome = drive(
            &http,
            &base,
            &people,
            LoadLimits {
                seconds: a.seconds,
                max_answers,
                held: a.held,
            },
        )
        .await?;
        running.stop().await?;
        anyhow::Ok(outcome.report(a.annotators))
    })?;
    let _ = std::fs::remove_dir_all(&dir);
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "serve bench ({}, {} annotators, pool {} with {pairs} pairs to label, overlap {}, pairs per /api/next: {}, \
             live tree every {} answers (0: none), service and load in one process on 127.0.0.1): {} answers in {:.2} s = {:.0} answers/s; \
             answer latency p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms; /api/next p50 {:.2} ms, p99 {:.2} ms; {} failed requests",
            db.backend.name(),
            report.annotators,
            a.pool.display(),
            a.annotators,
            a.held,
            a.retrain_every,
            report.answers,
            report.seconds,
            report.per_second,
            report.answer_p50_ms,
            report.answer_p99_ms,
            report.answer_max_ms,
            report.next_p50_ms,
            report.next_p99_ms,
            report.errors
        );
    }
    Ok(())
}

/// Runs `ddt-train serve`.
pub(crate) fn run(a: ServeArgs) -> Result<()> {
    match &a.command {
        None => serve(&a.run),
        Some(ServeCommand::Export {
            db,
            pool,
            labels,
            out,
        }) => export(db, pool, *labels, out),
        Some(ServeCommand::Bench(b)) => bench(b),
    }
}

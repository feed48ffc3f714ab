//! The flags of `ddt-train serve`.

use std::net::SocketAddr;
use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};

/// `ddt-train serve`: run the service, or one of its commands.
#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
pub(crate) struct ServeArgs {
    #[command(subcommand)]
    pub command: Option<ServeCommand>,
    #[command(flatten)]
    pub run: ServeRunArgs,
}

#[derive(Subcommand)]
pub(crate) enum ServeCommand {
    /// Write a pool's consensus labels as a dataset file (`ddt-train train` reads it), straight
    /// from the database (the service may be running).
    Export {
        /// The database (a SQLite file or a postgres:// URL).
        #[arg(long, default_value = "labels.sqlite")]
        db: String,
        /// The pool: its name or id.
        #[arg(long)]
        pool: String,
        /// How a pair's answers become its label.
        #[arg(long, value_enum, default_value_t = LabelsArg::Majority)]
        labels: LabelsArg,
        /// The file to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Measure the service under load: a fresh database (a temporary SQLite file, or --db),
    /// the service in this process on 127.0.0.1, `--annotators` clients answering as fast as it
    /// hands out pairs; prints answers per second and latency percentiles.
    Bench(ServeBenchArgs),
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum LabelsArg {
    /// The answer most annotators gave; a tie between answers is 0.5.
    Majority,
    /// The mean answer (a soft label).
    Mean,
}

#[derive(Args)]
pub(crate) struct ServeRunArgs {
    /// Where to listen. The default serves this machine only.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// The database: a SQLite file (created if missing) or a postgres://USER@HOST/DB URL.
    #[arg(long, default_value = "labels.sqlite")]
    pub db: String,
    /// The admin token's file: read when it exists, created (mode 0600) when not. Without it a
    /// new admin token is made and printed at every start.
    #[arg(long)]
    pub admin_token_file: Option<PathBuf>,
    /// The explorer's release build to serve (`cd www && trunk build --release`).
    #[arg(long, default_value = "www/dist")]
    pub www: PathBuf,
    /// An origin (scheme://host:port) other than the service's own that may call the API;
    /// repeat for several. Without it cross-origin requests are refused.
    #[arg(long = "allow-origin")]
    pub allow_origins: Vec<String>,
    /// Annotators per pair, for pools uploaded without `overlap`.
    #[arg(long, default_value_t = 1)]
    pub overlap: usize,
    /// Retrain each pool's live tree after this many new answers, in the background (0: never).
    #[arg(long, default_value_t = 50)]
    pub retrain_every: usize,
    /// Seconds a handed-out pair stays with its annotator before it goes back to the queue.
    #[arg(long, default_value_t = 600.0)]
    pub lease: f64,
    /// Days an invite link works.
    #[arg(long, default_value_t = 7.0)]
    pub invite_days: f64,
    /// The address invite links point at (default: http:// and the address it listens on).
    #[arg(long)]
    pub public_url: Option<String>,
    /// The most a pool upload may hold, MiB.
    #[arg(long, default_value_t = 256)]
    pub max_pool_mb: usize,
    /// Cap the SQLite file at this many MiB (writes past it are refused, as on a full disk).
    #[arg(long)]
    pub max_db_mb: Option<u64>,
}

#[derive(Args)]
pub(crate) struct ServeBenchArgs {
    /// The pool the annotators label (a dataset file).
    #[arg(long, default_value = "www/pools/cartpole.safetensors")]
    pub pool: PathBuf,
    /// The database; default a new SQLite file in a temporary directory. A postgres:// URL
    /// gets a new pool in that database.
    #[arg(long)]
    pub db: Option<String>,
    /// Concurrent annotators.
    #[arg(long, default_value_t = 50)]
    pub annotators: usize,
    /// Stop after this many seconds.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Stop after this many answers (default: the pool's training pairs x the annotators, every
    /// pair answered by everyone: the overlap is the number of annotators).
    #[arg(long)]
    pub max_answers: Option<usize>,
    /// Pairs each /api/next asks for.
    #[arg(long, default_value_t = 4)]
    pub held: usize,
    /// Retrain the live tree after this many answers, as `serve` does (0: never).
    #[arg(long, default_value_t = 50)]
    pub retrain_every: usize,
    /// Print the report as one JSON line.
    #[arg(long)]
    pub json: bool,
}

//! The flags of `ddt-train loop`.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};

#[derive(Subcommand)]
pub(crate) enum LoopCommand {
    /// The RLHF loop on CartPole: PPO acts on the current reward tree, clips of its own episodes
    /// go to a teacher, the tree retrains from its previous weights, the agent goes on; each
    /// round writes rounds/NNN/ (tree.json, labels.safetensors, round.json) under each seed's
    /// directory.
    Cartpole(Box<LoopCartpoleArgs>),
    /// Tables (IQM with 95% bootstrap intervals over seeds) and a figure of return and theta*
    /// against labels, over the output directories of `loop cartpole` runs.
    Report {
        /// `loop cartpole --out` directories (each holds seed-N/ runs).
        #[arg(required = true)]
        runs: Vec<PathBuf>,
        /// Where to write README.md, summary.json and the figure.
        #[arg(long)]
        out: PathBuf,
        /// The return that counts as solved from the edge (of 200).
        #[arg(long, default_value_t = 150.0)]
        solved: f64,
    },
    /// One run's rounds (records, trees, the labels each added) as one JSON file the explorer
    /// opens with `?loop=URL`, to step through the rounds.
    Bundle {
        /// A run's directory (seed-N/ under a `loop cartpole --out`).
        run: PathBuf,
        /// The file to write.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum LoopStartArg {
    /// The usual start.
    In,
    /// The track's edge.
    Out,
    /// Each episode one or the other, with probability 1/2.
    Both,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum TeacherArg {
    /// The larger true return.
    Oracle,
    /// Bradley-Terry, rationality 1.
    Stochastic,
    /// The oracle, flipped with probability 0.1.
    Mistake,
    /// Earlier steps discounted by 0.9.
    Myopic,
    /// Queries with both returns under 0.1 of the return scale dropped.
    Skip,
    /// A tie when the returns differ by less than 0.1 of the return scale.
    Equal,
    /// People: each round's queries are written as a label pool, and the round waits for an
    /// answers file in --answers.
    File,
    /// People through the label service (`ddt-train serve` at --service): the run's pool
    /// grows by each round's queries, and the round waits for their answers.
    Service,
    /// Nobody: the pool's tree throughout (the no-loop baseline, the same agent steps).
    None,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum QueryArg {
    /// Uniformly among the candidates.
    Random,
    /// The current tree's P(b preferred) nearest 1/2.
    Uncertain,
    /// The largest spread of P(b preferred) over an ensemble of trees on bootstrap resamples.
    Disagreement,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum LoopPreset {
    /// Toy sizes for smoke tests (small PPO rollouts, the fast pool).
    Fast,
    /// The paper's PPO and pool.
    Paper,
}

#[derive(Args)]
pub(crate) struct LoopCartpoleArgs {
    /// Where the agent's episodes start while it trains (evaluation runs both starts).
    #[arg(long, value_enum, default_value = "both")]
    pub(crate) start: LoopStartArg,
    /// Who answers the queries.
    #[arg(long, value_enum, default_value = "oracle")]
    pub(crate) teacher: TeacherArg,
    /// With --teacher file: the directory answers files are looked for in.
    #[arg(long)]
    pub(crate) answers: Option<PathBuf>,
    /// With --teacher file: give up after this many seconds without answers. With --teacher
    /// service: the round's deadline (then it goes on with the queries answered, if at least
    /// --min-answers).
    #[arg(long)]
    pub(crate) answers_timeout: Option<u64>,
    /// With --teacher service: the service's address.
    #[arg(long, value_name = "URL")]
    pub(crate) service: Option<String>,
    /// With --teacher service: the file holding the service's admin token (the one `serve
    /// --admin-token-file` writes).
    #[arg(long)]
    pub(crate) admin_token_file: Option<PathBuf>,
    /// With --teacher service: the run's pool on the service, seed-N appended (default: the
    /// --out directory's name).
    #[arg(long)]
    pub(crate) service_pool: Option<String>,
    /// With --teacher service: people per query.
    #[arg(long, default_value_t = 1)]
    pub(crate) overlap: usize,
    /// With --teacher service: make an invite link for each of these names with the pool
    /// (printed, and kept in seed-N/invites.json).
    #[arg(long, value_delimiter = ',')]
    pub(crate) invite: Vec<String>,
    /// With --teacher service and --answers-timeout: the fewest queries answered a round goes
    /// on with at its deadline.
    #[arg(long, default_value_t = 1)]
    pub(crate) min_answers: usize,
    /// How queries are chosen among the candidates.
    #[arg(long, value_enum, default_value = "disagreement")]
    pub(crate) query: QueryArg,
    /// Label budgets to report at (the loop asks until the largest).
    #[arg(long, value_delimiter = ',', default_values_t = [50, 100, 200])]
    pub(crate) labels: Vec<usize>,
    /// Queries per round.
    #[arg(long, default_value_t = 25)]
    pub(crate) per_round: usize,
    /// Agent steps per round (whole PPO rollouts of 5 x 2048; with the defaults, 9 rounds of
    /// 61,440 steps, 553k in all, about the paper's 500k).
    #[arg(long, default_value_t = 61_440)]
    pub(crate) steps_per_round: usize,
    /// States per clip (the paper's CartPole snippets: 20).
    #[arg(long, default_value_t = 20)]
    pub(crate) clip_len: usize,
    /// Candidate pairs drawn per query (B-Pref's large_batch).
    #[arg(long, default_value_t = 10)]
    pub(crate) candidates: usize,
    /// Trees in the disagreement ensemble.
    #[arg(long, default_value_t = 3)]
    pub(crate) ensemble: usize,
    /// Retrain each tree from a fresh initialisation instead of its previous weights.
    #[arg(long)]
    pub(crate) from_scratch: bool,
    /// Training pairs each retraining after the first passes over at most (its epochs:
    /// this / the training pairs, at least 1 and at most the preset's 50; the first training,
    /// on the pool, runs the preset's epochs; early stopping still keeps the best epoch).
    #[arg(long, default_value_t = 5_000)]
    pub(crate) retrain_pairs: usize,
    /// Evaluation episodes per start, every round.
    #[arg(long, default_value_t = 20)]
    pub(crate) eval_episodes: usize,
    /// Rounds at most (every run has the pool's round, one per --per-round labels up to the
    /// last budget and a last one: the same agent steps whatever the teacher skips).
    #[arg(long, default_value_t = 200)]
    pub(crate) max_rounds: usize,
    /// The initial labels: `paper` (the usual-start dataset of --pool-seed), `none`, or a
    /// CartPole dataset file.
    #[arg(long, default_value = "paper")]
    pub(crate) pool: String,
    /// Seed of the generated pool.
    #[arg(long, default_value_t = 0)]
    pub(crate) pool_seed: u64,
    /// Seeds (each its own run, seed-N/ under --out).
    #[arg(long, default_value_t = 1)]
    pub(crate) seeds: u64,
    /// The first seed.
    #[arg(long, default_value_t = 0)]
    pub(crate) first_seed: u64,
    /// Sizes: the paper's PPO and pool, or toy ones.
    #[arg(long, value_enum, default_value = "paper")]
    pub(crate) preset: LoopPreset,
    /// The output directory.
    #[arg(long)]
    pub(crate) out: PathBuf,
    /// Continue the runs in --out with the same settings.
    #[arg(long)]
    pub(crate) resume: bool,
    /// Progress: a line per round on stderr, JSON lines, or nothing.
    #[arg(long, value_enum, default_value = "lines")]
    pub(crate) progress: LoopProgress,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum LoopProgress {
    /// One line per round.
    Lines,
    /// One JSON object per round.
    Json,
    /// Nothing.
    Silent,
}

//! Training progress: an indicatif bar per epoch, JSON lines for scripts, or silence.

use indicatif::{ProgressBar, ProgressStyle};

use ddt_learn::metrics::{EpochMetrics, Progress};

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgressMode {
    /// A bar per epoch on stderr, with the running loss; one summary line per epoch.
    Bar,
    /// One JSON object per epoch on stdout (`{"epoch": .., "train_loss": .., ...}`).
    Json,
    /// Nothing.
    Silent,
}

/// A [`Progress`] for a mode.
pub struct Reporter {
    mode: ProgressMode,
    bar: Option<ProgressBar>,
}

impl Reporter {
    /// A reporter in `mode`.
    pub fn new(mode: ProgressMode) -> Self {
        Self { mode, bar: None }
    }
}

impl Progress for Reporter {
    fn batch(&mut self, epoch: usize, done: usize, total: usize, loss: f64) {
        if self.mode != ProgressMode::Bar {
            return;
        }
        let bar = self.bar.get_or_insert_with(|| {
            let b = ProgressBar::new(total as u64);
            b.set_style(
                ProgressStyle::with_template(
                    "epoch {prefix:>3} [{bar:30}] {pos}/{len} batches  loss {msg}  {elapsed}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            b.set_prefix(epoch.to_string());
            b
        });
        bar.set_position(done as u64);
        if done.is_multiple_of(16) || done == total {
            bar.set_message(format!("{loss:.4}"));
        }
    }

    fn epoch(&mut self, m: &EpochMetrics) {
        match self.mode {
            ProgressMode::Bar => {
                if let Some(b) = self.bar.take() {
                    b.finish_and_clear();
                }
                let argmax = match (m.accuracy_argmax, m.tie_rate_argmax) {
                    (Some(a), Some(t)) => {
                        format!("  argmax {:.2}% (ties {:.1}%)", 100.0 * a, 100.0 * t)
                    }
                    _ => String::new(),
                };
                eprintln!(
                    "epoch {:>3}  train loss {:.4}  val loss {:.4}  val acc soft {:.2}%{argmax}  {:.1}s",
                    m.epoch,
                    m.train_loss,
                    m.validation_loss,
                    100.0 * m.accuracy_soft,
                    m.seconds
                );
            }
            ProgressMode::Json => println!("{}", serde_json::to_string(m).unwrap_or_default()),
            ProgressMode::Silent => {}
        }
    }
}

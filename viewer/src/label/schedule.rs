//! When the label tab shows what its trainer learnt: the one policy of the worker and of the page's
//! own training where no worker starts. A trainer works in slices ([`WORKER`], [`PAGE`]); after
//! each, [`Shown::next`] says what to show: a new best tree at most every [`POST_EVERY_MS`], the
//! tree in training as it stands when no better one would come within about [`LIVE_EVERY_MS`],
//! the best one again when training stops, otherwise the numbers.

use ddt_core::RewardTree;

use crate::label::training::{LiveTrainer, TrainerStatus};

/// How long a trainer works before it lets others run, and how long it then rests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slicing {
    /// Milliseconds of training per slice.
    pub slice_ms: f64,
    /// Milliseconds of rest after each slice.
    pub rest_ms: i32,
}

/// In the worker: 30 ms of training between looks at its message queue, then 20 ms of rest, at
/// most 60% of a core, so on a 2-core machine the page's thread and its compositor keep theirs.
pub const WORKER: Slicing = Slicing {
    slice_ms: 30.0,
    rest_ms: 20,
};

/// On the page, where no worker starts: 8 ms slices, well inside a 60 Hz frame's budget with
/// drawing, one after another (the page's other tasks run between them).
pub const PAGE: Slicing = Slicing {
    slice_ms: 8.0,
    rest_ms: 0,
};

/// A changed tree is shown at most this often (ms).
pub const POST_EVERY_MS: f64 = 250.0;
/// The tree in training is shown as it stands when no better tree would otherwise have come for
/// this long by the end of the next training step, so the tree panel changes at least once a
/// second while training runs (an epoch on an Atari pool takes seconds in wasm, one step of
/// [`crate::label::training::CONV_BATCH_PAIRS`] pairs 0.2-0.6 s, and answers that come faster
/// restart the epoch).
pub const LIVE_EVERY_MS: f64 = 850.0;

/// What to show after a slice of training.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Post {
    /// The best tree (a new one, or again after a mid-epoch one once training stops).
    Best,
    /// The tree in training, mid-epoch.
    Live,
    /// Only the numbers.
    Status,
    /// Nothing yet (the last post was under [`POST_EVERY_MS`] ago).
    Nothing,
}

/// The moment after a slice of training, as [`what_to_post`] weighs it (times in ms).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PostClock {
    /// Since the last post.
    pub since_post: f64,
    /// Since the last tree posted.
    pub since_tree: f64,
    /// Until the trainer's next look (after its rest and the next training step), estimated.
    pub next_look: f64,
}

/// What to post: `best_is_new` whether the best tree is one the page has not had,
/// `showing_live` whether the page shows a mid-epoch tree.
pub fn what_to_post(
    clock: PostClock,
    best_is_new: bool,
    running: bool,
    showing_live: bool,
) -> Post {
    if running && clock.since_post < POST_EVERY_MS {
        return Post::Nothing;
    }
    if best_is_new || !running && showing_live {
        return Post::Best;
    }
    // Waiting for the next step would leave the panel unchanged past LIVE_EVERY_MS.
    if running && clock.since_tree + clock.next_look >= LIVE_EVERY_MS {
        return Post::Live;
    }
    Post::Status
}

/// What has been shown of a trainer's trees, and what to show after each slice: the one policy
/// the worker and the page's own training follow ([`what_to_post`] on the clock it keeps).
#[derive(Debug, Clone, PartialEq)]
pub struct Shown {
    /// When anything was last shown (ms).
    posted_at: f64,
    /// When a tree was last shown, and whether it was a mid-epoch one.
    tree_posted_at: f64,
    showing_live: bool,
    /// When the last slice of the current run ended (`-inf` between runs).
    looked_at: f64,
    /// The trainer's version of the best tree last shown.
    posted_version: u64,
}

impl Default for Shown {
    fn default() -> Self {
        Self {
            posted_at: f64::NEG_INFINITY,
            tree_posted_at: f64::NEG_INFINITY,
            showing_live: false,
            looked_at: f64::NEG_INFINITY,
            posted_version: 0,
        }
    }
}

impl Shown {
    /// After a slice that ended at `now` (ms) and whose longest step took `step` ms: what to
    /// show ([`Post::Nothing`]: nothing), with the tree to show (for [`Post::Best`] and
    /// [`Post::Live`]) and the trainer's numbers.
    pub fn next(
        &mut self,
        trainer: &LiveTrainer,
        step: f64,
        now: f64,
    ) -> (Post, Option<RewardTree>, Option<TrainerStatus>) {
        let running = trainer.is_running();
        // The next look comes about as long after this one as this one after the last (rest,
        // a busy machine's delay and a step), and at least a step from now.
        let next_look = step.max(now - self.looked_at).min(LIVE_EVERY_MS);
        self.looked_at = if running { now } else { f64::NEG_INFINITY };
        let version = trainer.version();
        let best_is_new = trainer.tree().is_some() && version != self.posted_version;
        let clock = PostClock {
            since_post: now - self.posted_at,
            since_tree: now - self.tree_posted_at,
            next_look,
        };
        let post = what_to_post(clock, best_is_new, running, self.showing_live);
        let (tree, status) = match post {
            Post::Nothing => return (post, None, None),
            Post::Best => (trainer.tree().cloned(), trainer.status().cloned()),
            Post::Live => match trainer.live_tree().ok().flatten() {
                Some((tree, status)) => (Some(tree), Some(status)),
                None => (None, trainer.status().cloned()),
            },
            Post::Status => (None, trainer.status().cloned()),
        };
        if status.is_none() {
            return (Post::Nothing, None, None); // nothing trained yet
        }
        self.posted_at = now;
        if tree.is_some() {
            self.tree_posted_at = now;
            self.showing_live = post == Post::Live;
            if post == Post::Best {
                self.posted_version = version;
            }
        }
        (post, tree, status)
    }

    /// A new trainer (another tree choice): nothing of it has been shown.
    pub fn restart(&mut self) {
        self.posted_version = 0;
        self.showing_live = false;
    }
}

#[cfg(test)]
mod tests {
    use super::{what_to_post, Post, PostClock, LIVE_EVERY_MS, POST_EVERY_MS};

    #[test]
    fn a_slow_epoch_shows_its_tree_mid_epoch_and_the_best_one_at_the_end() {
        let clock = |since_post, since_tree, next_look| PostClock {
            since_post,
            since_tree,
            next_look,
        };
        let soon = POST_EVERY_MS / 2.0;
        let late = LIVE_EVERY_MS + 1.0;
        // Within the post interval nothing goes while training runs.
        assert_eq!(
            what_to_post(clock(soon, late, 0.0), true, true, false),
            Post::Nothing
        );
        // A new best tree goes first; without one, the tree in training once a second.
        assert_eq!(
            what_to_post(clock(late, late, 0.0), true, true, false),
            Post::Best
        );
        assert_eq!(
            what_to_post(clock(late, late, 0.0), false, true, false),
            Post::Live
        );
        let half = LIVE_EVERY_MS / 2.0;
        assert_eq!(
            what_to_post(clock(late, half, 10.0), false, true, true),
            Post::Status,
            "the next look comes in time"
        );
        assert_eq!(
            what_to_post(clock(late, half, 700.0), false, true, true),
            Post::Live,
            "the next look would be too late (a long Atari step, a busy machine): post now"
        );
        // When training stops, a page showing a mid-epoch tree gets the best one back.
        assert_eq!(
            what_to_post(clock(soon, soon, 0.0), false, false, true),
            Post::Best
        );
        assert_eq!(
            what_to_post(clock(soon, soon, 0.0), false, false, false),
            Post::Status
        );
    }
}

//! The label tab's training off the page's thread: a Web Worker (the `label-worker` binary, built
//! by trunk beside the explorer) holds the pool and a [`crate::label::training::LiveTrainer`],
//! trains on every batch of answers the page sends in [`crate::label::schedule::WORKER`]'s
//! slices, and posts what [`crate::label::schedule::Shown`] says to show. Its messages are
//! [`crate::label::wire`]'s. The page trains in its own slices where no worker starts.

#[cfg(target_arch = "wasm32")]
mod browser;

#[cfg(target_arch = "wasm32")]
pub use browser::{serve, LabelWorker};

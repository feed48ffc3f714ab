//! Runs on disk, as the trainer writes them: the request a run was started with and its
//! directory's name ([`request`]), and what a finished training writes ([`files`]). The
//! directory's layout (its file names) is ddt-learn's `RunDir`, which readers use too.

pub mod files;
pub mod request;

//! The preference pipeline, as named stages (after `imitation`):
//! trajectory source -> [`fragmenter`] (snippets) -> [`gatherer`] (labels) ->
//! [`dataset::PreferenceDataset`] -> batches; [`file`] stores a dataset on disk.

pub mod dataset;
pub mod file;
pub mod fragmenter;
pub mod gatherer;
pub mod store;
pub mod trajectory;

pub use dataset::{PairRecord, PreferenceDataset, SnippetRecord, Split};
pub use store::{ObservationData, ObservationStore};

//! The preference pipeline, as named stages (after `imitation`):
//! trajectory source -> [`fragmenter`] (snippets) -> [`gatherer`] (labels) ->
//! [`dataset::PreferenceDataset`] -> batches. The dataset, its observation [`store`] and its
//! [`file`] are ddt-learn's (the browser and Python read the same files with the same code).

pub use ddt_learn::dataset;
pub use ddt_learn::dataset::{file, store};
pub mod fragmenter;
pub mod gatherer;
pub mod trajectory;

pub use dataset::{PairRecord, PreferenceDataset, SnippetRecord, Split};
pub use store::{ObservationData, ObservationStore};

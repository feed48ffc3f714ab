//! The preference pipeline, as named stages (after `imitation`):
//! trajectory source -> [`fragmenter`] (snippets) -> [`gatherer`] (labels) ->
//! `ddt_learn::dataset::PreferenceDataset` -> batches. The dataset, its observation store and
//! its file are ddt-learn's (the browser and Python read the same files with the same code).

pub mod fragmenter;
pub mod gatherer;
pub mod trajectory;

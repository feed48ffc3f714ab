//! The RLHF loop's round logic, once for the command line, Python and the browser: the agent's
//! episodes cut into [`clips`], candidate pairs, queries chosen by a [`select`] rule, answered by a
//! [`teacher`] (B-Pref's six simulated ones, or a person), appended to a growing dataset
//! ([`labels`]), and the trees retrained from their previous weights ([`retrain`]);
//! [`reward_loop`] strings a round together.

pub mod clips;
pub mod labels;
pub mod retrain;
pub mod reward_loop;
pub mod select;
pub mod teacher;

#[cfg(test)]
pub(crate) mod tests_support {
    use crate::dataset::{PairRecord, PreferenceDataset, SnippetRecord, Split};

    /// `d` with one one-state pair, so a preset can size a model on it.
    pub fn one_pair(d: &PreferenceDataset) -> PreferenceDataset {
        let mut d = d.clone();
        let row = d
            .observations
            .push_f32(&vec![0.0; d.observations.row_len()])
            .unwrap();
        d.steps.push(row);
        d.snippets.push(SnippetRecord {
            offset: 0,
            len: 1,
            true_return: 0.0,
        });
        d.pairs.push(PairRecord {
            a: 0,
            b: 0,
            label: 0.5,
            split: Split::Train,
        });
        d
    }
}

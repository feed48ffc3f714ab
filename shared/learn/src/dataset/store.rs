//! Observations, stored once and referenced by index from snippets (MNIST trajectories reuse
//! the same images many times; frames stay u8 until a batch is made).

use crate::error::LearnError;

/// The observation values: f32, or u8 with a scale (value = byte * scale).
#[derive(Debug, Clone, PartialEq)]
pub enum ObservationData {
    /// Plain f32 values.
    F32(Vec<f32>),
    /// Bytes; the observation value is `byte as f32 * scale` (1/255 for images in [0, 1]).
    U8 {
        /// The bytes.
        data: Vec<u8>,
        /// Multiplier.
        scale: f32,
    },
}

/// N observations of one shape.
#[derive(Debug, Clone, PartialEq)]
pub struct ObservationStore {
    /// Shape of one observation: [features] or [C, H, W].
    pub shape: Vec<usize>,
    /// [N * prod(shape)] values.
    pub data: ObservationData,
}

impl ObservationStore {
    /// An empty f32 store of observations of `shape`.
    pub fn new_f32(shape: Vec<usize>) -> Self {
        Self {
            shape,
            data: ObservationData::F32(Vec::new()),
        }
    }

    /// Values per observation.
    pub fn row_len(&self) -> usize {
        self.shape.iter().product()
    }

    /// Number of observations.
    pub fn len(&self) -> usize {
        let n = match &self.data {
            ObservationData::F32(v) => v.len(),
            ObservationData::U8 { data, .. } => data.len(),
        };
        n.checked_div(self.row_len()).unwrap_or(0)
    }

    /// No observations.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends an f32 observation; returns its row index.
    pub fn push_f32(&mut self, obs: &[f32]) -> Result<usize, LearnError> {
        if obs.len() != self.row_len() {
            return Err(LearnError::input(
                "observation length",
                self.row_len().to_string(),
                obs.len(),
            ));
        }
        let row = self.len();
        match &mut self.data {
            ObservationData::F32(v) => v.extend_from_slice(obs),
            ObservationData::U8 { .. } => {
                return Err(LearnError::input(
                    "observation store",
                    "an f32 store",
                    "a u8 store",
                ));
            }
        }
        Ok(row)
    }

    /// Writes row `i` as f32 into `out` (len = row_len).
    pub fn row_into(&self, i: usize, out: &mut [f32]) {
        let n = self.row_len();
        match &self.data {
            ObservationData::F32(v) => out.copy_from_slice(&v[i * n..(i + 1) * n]),
            ObservationData::U8 { data, scale } => {
                for (o, &b) in out.iter_mut().zip(&data[i * n..(i + 1) * n]) {
                    *o = f32::from(b) * scale;
                }
            }
        }
    }

    /// Row `i` as f32.
    pub fn row(&self, i: usize) -> Vec<f32> {
        let mut v = vec![0.0; self.row_len()];
        self.row_into(i, &mut v);
        v
    }
}

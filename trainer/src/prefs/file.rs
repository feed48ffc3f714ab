//! The dataset file: a [safetensors](https://github.com/huggingface/safetensors) file, readable
//! from Python with the `safetensors` package or a few lines of numpy (`trainer/DATASETS.md`).
//!
//! Layout: 8 bytes little-endian header length N; N bytes of JSON header naming each tensor's
//! dtype, shape and byte range; the tensor bytes. Tensors:
//! - `observations`: [N_obs, ...shape], F32, or U8 with `observation_scale` in the metadata;
//! - `steps`: [T] I64, the observation row of each step;
//! - `snippets`: [S, 2] I64, (offset into steps, length);
//! - `pairs`: [P, 2] I64, (snippet a, snippet b);
//! - `labels`: [P] F32, probability that b is preferred;
//! - `split`: [P] U8, 0 train / 1 validation (optional: all train when absent);
//! - `snippet_returns`: [S] F32, true returns (optional; NaN = unknown).
//!
//! `__metadata__` holds one key, `ddt`, whose value is the [`DatasetMeta`] JSON.
//! Every size is checked against the file length before anything is allocated from it.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::DataError;
use crate::prefs::dataset::{DatasetMeta, PairRecord, PreferenceDataset, SnippetRecord, Split};
use crate::prefs::store::{ObservationData, ObservationStore};

/// Largest dataset file accepted (16 GiB).
pub const MAX_DATASET_BYTES: u64 = 16 << 30;
/// Largest JSON header accepted.
const MAX_HEADER_BYTES: u64 = 100 << 20;

#[derive(Debug, Serialize, Deserialize)]
struct TensorInfo {
    dtype: String,
    shape: Vec<usize>,
    data_offsets: [usize; 2],
}

fn dtype_size(dtype: &str) -> Option<usize> {
    match dtype {
        "U8" => Some(1),
        "F32" => Some(4),
        "I64" => Some(8),
        _ => None,
    }
}

/// Writes `dataset` to `path` atomically (temporary file, then rename).
pub fn write_dataset(path: &Path, dataset: &PreferenceDataset) -> Result<(), DataError> {
    dataset.validate(path)?;
    let n_obs = dataset.observations.len();
    let mut obs_shape = vec![n_obs];
    obs_shape.extend(&dataset.observations.shape);
    let mut meta = serde_json::to_value(&dataset.meta)
        .map_err(|e| DataError::invalid(path, "metadata", "serialisable metadata", e))?;
    let (obs_dtype, obs_bytes): (&str, Vec<u8>) = match &dataset.observations.data {
        ObservationData::F32(v) => ("F32", v.iter().flat_map(|x| x.to_le_bytes()).collect()),
        ObservationData::U8 { data, scale } => {
            meta["observation_scale"] = serde_json::json!(scale);
            ("U8", data.clone())
        }
    };
    let i64s = |v: &mut dyn Iterator<Item = usize>| -> Vec<u8> {
        v.flat_map(|x| (x as i64).to_le_bytes()).collect()
    };
    let tensors: Vec<(&str, &str, Vec<usize>, Vec<u8>)> = vec![
        ("observations", obs_dtype, obs_shape, obs_bytes),
        (
            "steps",
            "I64",
            vec![dataset.steps.len()],
            i64s(&mut dataset.steps.iter().copied()),
        ),
        (
            "snippets",
            "I64",
            vec![dataset.snippets.len(), 2],
            i64s(&mut dataset.snippets.iter().flat_map(|s| [s.offset, s.len])),
        ),
        (
            "pairs",
            "I64",
            vec![dataset.pairs.len(), 2],
            i64s(&mut dataset.pairs.iter().flat_map(|p| [p.a, p.b])),
        ),
        (
            "labels",
            "F32",
            vec![dataset.pairs.len()],
            dataset
                .pairs
                .iter()
                .flat_map(|p| p.label.to_le_bytes())
                .collect(),
        ),
        (
            "split",
            "U8",
            vec![dataset.pairs.len()],
            dataset
                .pairs
                .iter()
                .map(|p| u8::from(p.split == Split::Validation))
                .collect(),
        ),
        (
            "snippet_returns",
            "F32",
            vec![dataset.snippets.len()],
            dataset
                .snippets
                .iter()
                .flat_map(|s| s.true_return.to_le_bytes())
                .collect(),
        ),
    ];
    let mut header = serde_json::Map::new();
    let mut offset = 0;
    for (name, dtype, shape, bytes) in &tensors {
        header.insert(
            (*name).into(),
            serde_json::to_value(TensorInfo {
                dtype: (*dtype).into(),
                shape: shape.clone(),
                data_offsets: [offset, offset + bytes.len()],
            })
            .unwrap_or_default(),
        );
        offset += bytes.len();
    }
    header.insert(
        "__metadata__".into(),
        serde_json::json!({ "ddt": meta.to_string() }),
    );
    let mut header = serde_json::Value::Object(header).to_string().into_bytes();
    while !header.len().is_multiple_of(8) {
        header.push(b' ');
    }
    let mut out = Vec::with_capacity(8 + header.len() + offset);
    out.extend((header.len() as u64).to_le_bytes());
    out.extend(header);
    for (_, _, _, bytes) in tensors {
        out.extend(bytes);
    }
    ddt_core::io::write_atomic(path, &out).map_err(DataError::io(path))
}

struct Reader<'a> {
    path: &'a Path,
    header: BTreeMap<String, TensorInfo>,
    data: &'a [u8],
}

impl Reader<'_> {
    fn tensor(
        &self,
        name: &str,
        dtype: &[&str],
        rank: usize,
    ) -> Result<Option<(&TensorInfo, &[u8])>, DataError> {
        let Some(info) = self.header.get(name) else {
            return Ok(None);
        };
        let field = format!("tensor `{name}`");
        if !dtype.contains(&info.dtype.as_str()) {
            return Err(DataError::invalid(
                self.path,
                field,
                format!("dtype {}", dtype.join(" or ")),
                &info.dtype,
            ));
        }
        if info.shape.len() != rank {
            return Err(DataError::invalid(
                self.path,
                field,
                format!("{rank} dimensions"),
                format!("shape {:?}", info.shape),
            ));
        }
        let size = dtype_size(&info.dtype).unwrap_or(1);
        let count = info.shape.iter().try_fold(size, |a, &d| a.checked_mul(d));
        let [start, end] = info.data_offsets;
        if start > end || end > self.data.len() || count != Some(end - start) {
            return Err(DataError::invalid(
                self.path,
                field,
                format!(
                    "byte range inside the {}-byte data section holding shape {:?} of {}",
                    self.data.len(),
                    info.shape,
                    info.dtype
                ),
                format!("bytes {start}..{end}"),
            ));
        }
        Ok(Some((info, &self.data[start..end])))
    }

    fn required(
        &self,
        name: &str,
        dtype: &[&str],
        rank: usize,
    ) -> Result<(&TensorInfo, &[u8]), DataError> {
        self.tensor(name, dtype, rank)?.ok_or_else(|| {
            DataError::invalid(self.path, format!("tensor `{name}`"), "present", "missing")
        })
    }

    fn indices(&self, name: &str, bytes: &[u8]) -> Result<Vec<usize>, DataError> {
        bytes
            .chunks_exact(8)
            .enumerate()
            .map(|(i, c)| {
                let v = i64::from_le_bytes(c.try_into().unwrap_or([0; 8]));
                usize::try_from(v).map_err(|_| {
                    DataError::invalid(self.path, format!("{name}[{i}]"), "a non-negative index", v)
                })
            })
            .collect()
    }
}

fn f32s(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// Reads and validates a dataset file.
pub fn read_dataset(path: &Path) -> Result<PreferenceDataset, DataError> {
    let len = std::fs::metadata(path).map_err(DataError::io(path))?.len();
    if len > MAX_DATASET_BYTES {
        return Err(DataError::invalid(
            path,
            "size",
            format!("at most {MAX_DATASET_BYTES} bytes"),
            len,
        ));
    }
    if len < 8 {
        return Err(DataError::invalid(
            path,
            "header length",
            "8 bytes",
            format!("a {len}-byte file (truncated?)"),
        ));
    }
    let bytes = std::fs::read(path).map_err(DataError::io(path))?;
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap_or([0; 8]));
    if n > MAX_HEADER_BYTES || n > len - 8 {
        return Err(DataError::invalid(
            path,
            "header length",
            format!(
                "at most {} bytes (the rest of the file)",
                (len - 8).min(MAX_HEADER_BYTES)
            ),
            n,
        ));
    }
    let n = n as usize;
    let header: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(&bytes[8..8 + n])
            .map_err(|e| DataError::invalid(path, "header", "a safetensors JSON header", e))?;
    let mut tensors = BTreeMap::new();
    let mut meta_text = None;
    for (k, v) in header {
        if k == "__metadata__" {
            meta_text = v.get("ddt").and_then(|m| m.as_str()).map(str::to_owned);
        } else {
            let info: TensorInfo = serde_json::from_value(v).map_err(|e| {
                DataError::invalid(
                    path,
                    format!("header entry `{k}`"),
                    "{dtype, shape, data_offsets}",
                    e,
                )
            })?;
            if dtype_size(&info.dtype).is_none() {
                return Err(DataError::invalid(
                    path,
                    format!("tensor `{k}`"),
                    "dtype U8, F32 or I64",
                    info.dtype,
                ));
            }
            tensors.insert(k, info);
        }
    }
    let meta_text = meta_text.ok_or_else(|| {
        DataError::invalid(
            path,
            "__metadata__.ddt",
            "the dataset metadata (JSON string)",
            "missing",
        )
    })?;
    let meta_value: serde_json::Value = serde_json::from_str(&meta_text)
        .map_err(|e| DataError::invalid(path, "__metadata__.ddt", "JSON", e))?;
    let meta: DatasetMeta = serde_json::from_value(meta_value.clone()).map_err(|e| {
        DataError::invalid(
            path,
            "__metadata__.ddt",
            "dataset metadata (format, version, environment, source, labeler)",
            e,
        )
    })?;
    let r = Reader {
        path,
        header: tensors,
        data: &bytes[8 + n..],
    };

    let (obs_info, obs_bytes) = r.required(
        "observations",
        &["F32", "U8"],
        r.header
            .get("observations")
            .map_or(2, |t| t.shape.len().max(2)),
    )?;
    let shape = obs_info.shape[1..].to_vec();
    let data = if obs_info.dtype == "U8" {
        let scale = meta_value
            .get("observation_scale")
            .and_then(serde_json::Value::as_f64)
            .unwrap_or(1.0 / 255.0) as f32;
        if !(scale.is_finite() && scale > 0.0) {
            return Err(DataError::invalid(
                path,
                "__metadata__.ddt.observation_scale",
                "a finite number > 0",
                scale,
            ));
        }
        ObservationData::U8 {
            data: obs_bytes.to_vec(),
            scale,
        }
    } else {
        ObservationData::F32(f32s(obs_bytes))
    };
    let (_, steps) = r.required("steps", &["I64"], 1)?;
    let steps = r.indices("steps", steps)?;
    let (_, snippets) = r.required("snippets", &["I64"], 2)?;
    let snippets = r.indices("snippets", snippets)?;
    if snippets.len() % 2 != 0 || r.header["snippets"].shape[1] != 2 {
        return Err(DataError::invalid(
            path,
            "tensor `snippets`",
            "shape [S, 2]",
            format!("{:?}", r.header["snippets"].shape),
        ));
    }
    let (_, pairs) = r.required("pairs", &["I64"], 2)?;
    let pairs = r.indices("pairs", pairs)?;
    if r.header["pairs"].shape[1] != 2 {
        return Err(DataError::invalid(
            path,
            "tensor `pairs`",
            "shape [P, 2]",
            format!("{:?}", r.header["pairs"].shape),
        ));
    }
    let n_pairs = pairs.len() / 2;
    let (linfo, labels) = r.required("labels", &["F32"], 1)?;
    if linfo.shape[0] != n_pairs {
        return Err(DataError::invalid(
            path,
            "tensor `labels`",
            format!("{n_pairs} labels (one per pair)"),
            linfo.shape[0],
        ));
    }
    let labels = f32s(labels);
    let split = match r.tensor("split", &["U8"], 1)? {
        None => vec![0u8; n_pairs],
        Some((info, b)) => {
            if info.shape[0] != n_pairs {
                return Err(DataError::invalid(
                    path,
                    "tensor `split`",
                    format!("{n_pairs} values (one per pair)"),
                    info.shape[0],
                ));
            }
            if let Some(i) = b.iter().position(|&v| v > 1) {
                return Err(DataError::invalid(
                    path,
                    format!("split[{i}]"),
                    "0 (train) or 1 (validation)",
                    b[i],
                ));
            }
            b.to_vec()
        }
    };
    let n_snip = snippets.len() / 2;
    let returns = match r.tensor("snippet_returns", &["F32"], 1)? {
        None => vec![f32::NAN; n_snip],
        Some((info, b)) => {
            if info.shape[0] != n_snip {
                return Err(DataError::invalid(
                    path,
                    "tensor `snippet_returns`",
                    format!("{n_snip} values (one per snippet)"),
                    info.shape[0],
                ));
            }
            f32s(b)
        }
    };
    let dataset = PreferenceDataset {
        observations: ObservationStore { shape, data },
        steps,
        snippets: snippets
            .chunks_exact(2)
            .zip(returns)
            .map(|(c, r)| SnippetRecord {
                offset: c[0],
                len: c[1],
                true_return: r,
            })
            .collect(),
        pairs: pairs
            .chunks_exact(2)
            .zip(labels)
            .zip(split)
            .map(|((c, label), s)| PairRecord {
                a: c[0],
                b: c[1],
                label,
                split: if s == 1 {
                    Split::Validation
                } else {
                    Split::Train
                },
            })
            .collect(),
        meta,
    };
    dataset.validate(path)?;
    Ok(dataset)
}

//! Sample states bundled with the explorer (`www/samples/*.json`): real inputs to try a tree on
//! and to draw its synthetic traces from. Written by `ddt-train data samples`, read here by the
//! browser, with u8 pixels as base64url text ([`crate::codec`]).

use serde::{Deserialize, Serialize};

use crate::codec::{decode_base64url, encode_base64url, from_u8_levels};
use crate::error::FormatError;

/// The format name in every sample file.
pub const SAMPLES_FORMAT: &str = "ddt-samples";

/// Sample files are bounded before parsing (a few hundred digits are ~300 KB).
pub const MAX_SAMPLES_BYTES: usize = 16 << 20;

/// One sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sample {
    /// What it is (a digit's class).
    pub label: String,
    /// C * H * W u8 levels, base64url.
    pub pixels: String,
}

/// A set of image samples of one shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleSet {
    /// [`SAMPLES_FORMAT`].
    pub format: String,
    /// 1.
    pub version: u32,
    /// Channels.
    pub channels: usize,
    /// Height.
    pub height: usize,
    /// Width.
    pub width: usize,
    /// Where the samples come from.
    pub source: String,
    /// The samples.
    pub samples: Vec<Sample>,
}

impl SampleSet {
    /// A set from u8 images (each `channels * height * width` levels).
    pub fn from_images(
        (channels, height, width): (usize, usize, usize),
        source: &str,
        images: &[(String, &[u8])],
    ) -> Self {
        Self {
            format: SAMPLES_FORMAT.into(),
            version: 1,
            channels,
            height,
            width,
            source: source.into(),
            samples: images
                .iter()
                .map(|(label, px)| Sample {
                    label: label.clone(),
                    pixels: encode_base64url(px),
                })
                .collect(),
        }
    }

    /// Parses and checks a sample file: format, version, and every sample's length.
    pub fn from_json(text: &str) -> Result<Self, FormatError> {
        if text.len() > MAX_SAMPLES_BYTES {
            return Err(FormatError::TooLarge {
                found: text.len(),
                limit: MAX_SAMPLES_BYTES,
            });
        }
        let set: Self = serde_json::from_str(text).map_err(|e| FormatError::Schema {
            path: ".".into(),
            message: e.to_string(),
        })?;
        if set.format != SAMPLES_FORMAT || set.version != 1 {
            return Err(FormatError::invalid(
                "format",
                format!("{SAMPLES_FORMAT} version 1"),
                format!("{} version {}", set.format, set.version),
            ));
        }
        let len = set.state_len();
        for (i, s) in set.samples.iter().enumerate() {
            let px = decode_base64url(&s.pixels, len).map_err(|e| {
                FormatError::invalid(format!("samples[{i}].pixels"), "base64url", e)
            })?;
            if px.len() != len {
                return Err(FormatError::invalid(
                    format!("samples[{i}].pixels"),
                    format!(
                        "{len} bytes ({}x{}x{})",
                        set.channels, set.height, set.width
                    ),
                    format!("{} bytes", px.len()),
                ));
            }
        }
        Ok(set)
    }

    /// Values per sample.
    pub fn state_len(&self) -> usize {
        self.channels
            .saturating_mul(self.height)
            .saturating_mul(self.width)
    }

    /// Sample `i` as pixel values in `[black, white]` (checked by [`Self::from_json`]).
    pub fn state(&self, i: usize, black: f32, white: f32) -> Option<Vec<f32>> {
        let px = decode_base64url(&self.samples.get(i)?.pixels, self.state_len()).ok()?;
        Some(from_u8_levels(&px, black, white))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_checks() {
        let a = [0u8, 128, 255, 7];
        let b = [1u8, 2, 3, 4];
        let set = SampleSet::from_images(
            (1, 2, 2),
            "test",
            &[("a".into(), &a[..]), ("b".into(), &b[..])],
        );
        let text = serde_json::to_string(&set).unwrap();
        let back = SampleSet::from_json(&text).unwrap();
        assert_eq!(back, set);
        assert_eq!(back.state(0, 0.0, 1.0).unwrap()[2], 1.0);
        assert_eq!(back.state(1, 0.0, 255.0).unwrap(), vec![1.0, 2.0, 3.0, 4.0]);
        let short = text.replace(&set.samples[1].pixels, "AQID");
        let err = SampleSet::from_json(&short).unwrap_err().to_string();
        assert!(
            err.contains("samples[1].pixels") && err.contains("expected 4 bytes"),
            "{err}"
        );
        let err = SampleSet::from_json(&text.replace("ddt-samples", "x"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("expected ddt-samples version 1"), "{err}");
    }
}

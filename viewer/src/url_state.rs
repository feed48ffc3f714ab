//! The view in the URL hash, so a view can be shared: `#tree=<url>&node=<i>&x=<input>`.
//!
//! Features are written as comma-separated numbers; images as `u8:` + base64url of their u8
//! levels (the draw pad paints in u8 levels, so the hash holds the image exactly). Everything is
//! optional and checked: a hash that does not fit the tree is ignored, never half-applied.

use ddt_core::codec::{decode_base64url, encode_base64url, from_u8_levels, to_u8_levels};
use ddt_core::format::InputSpec;

/// Hashes longer than this are ignored (a 4x84x84 stack is ~38k characters).
pub const MAX_HASH_LEN: usize = 64 * 1024;

/// What the hash says.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ViewState {
    /// The tree's URL (only trees loaded from a URL can be shared).
    pub tree: Option<String>,
    /// The selected node.
    pub node: Option<usize>,
    /// The input, encoded.
    pub input: Option<String>,
}

fn escape(s: &str) -> String {
    // Percent-encode what would break `k=v&k=v` parsing and every non-ASCII byte (UTF-8 is
    // restored by `unescape`); URLs otherwise stay readable.
    s.bytes()
        .map(|b| match b {
            b'%' | b'&' | b'=' | b'#' | b' ' | b'+' => format!("%{b:02X}"),
            _ if b.is_ascii_graphic() => char::from(b).to_string(),
            _ => format!("%{b:02X}"),
        })
        .collect()
}

fn unescape(s: &str) -> Option<String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = s.get(i + 1..i + 3)?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

impl ViewState {
    /// The hash text (without `#`).
    pub fn to_hash(&self) -> String {
        let mut parts = Vec::new();
        if let Some(t) = &self.tree {
            parts.push(format!("tree={}", escape(t)));
        }
        if let Some(n) = self.node {
            parts.push(format!("node={n}"));
        }
        if let Some(x) = &self.input {
            parts.push(format!("x={}", escape(x)));
        }
        parts.join("&")
    }

    /// Parses a hash (with or without `#`); unknown keys and malformed values are dropped.
    pub fn from_hash(hash: &str) -> Self {
        let hash = hash.strip_prefix('#').unwrap_or(hash);
        let mut v = Self::default();
        if hash.len() > MAX_HASH_LEN {
            return v;
        }
        for part in hash.split('&') {
            let Some((k, val)) = part.split_once('=') else {
                continue;
            };
            let Some(val) = unescape(val) else { continue };
            match k {
                "tree" if !val.is_empty() => v.tree = Some(val),
                "node" => v.node = val.parse().ok(),
                "x" if !val.is_empty() => v.input = Some(val),
                _ => {}
            }
        }
        v
    }
}

/// The input as hash text: images as u8 levels, features as numbers.
pub fn encode_input(spec: &InputSpec, values: &[f32]) -> String {
    match spec {
        InputSpec::Image { value_range, .. } => format!(
            "u8:{}",
            encode_base64url(&to_u8_levels(values, value_range[0], value_range[1]))
        ),
        InputSpec::Features { .. } => values
            .iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(","),
    }
}

/// Hash text back to an input of `len` values for `spec`; `None` if it does not fit.
pub fn decode_input(spec: &InputSpec, len: usize, text: &str) -> Option<Vec<f32>> {
    match spec {
        InputSpec::Image { value_range, .. } => {
            let levels = decode_base64url(text.strip_prefix("u8:")?, len).ok()?;
            (levels.len() == len).then(|| from_u8_levels(&levels, value_range[0], value_range[1]))
        }
        InputSpec::Features { .. } => {
            let values: Vec<f32> = text
                .split(',')
                .map(|s| s.parse::<f32>().ok().filter(|v| v.is_finite()))
                .collect::<Option<_>>()?;
            (values.len() == len).then_some(values)
        }
    }
}

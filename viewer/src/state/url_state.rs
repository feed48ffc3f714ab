//! The view in the URL hash, so a view can be shared: `#tree=<url>&node=<i>&x=<input>`, and
//! the tree panel's navigation: `mode=focus|whole`, `open=<slots>` (expanded nodes),
//! `thr=<reach threshold>`, `zoom=<z>&at=<cx>,<cy>` (the camera).
//!
//! Features are written as comma-separated numbers; images as `u8:` + base64url of their u8
//! levels (the draw pad paints in u8 levels, so the hash holds the image exactly). Everything is
//! optional and checked: a hash that does not fit the tree is ignored, never half-applied.

use ddt_core::codec::{decode_base64url, encode_base64url, from_u8_levels, to_u8_levels};
use ddt_core::format::InputSpec;

use crate::state::navigation::{Camera, Mode};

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
    /// The tree panel's mode.
    pub mode: Option<Mode>,
    /// Expanded nodes.
    pub open: Vec<usize>,
    /// The reach threshold.
    pub threshold: Option<f32>,
    /// The camera.
    pub camera: Option<Camera>,
}

/// Expanded nodes a hash may list (more are dropped).
pub const MAX_OPEN: usize = 4096;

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
        if let Some(m) = self.mode {
            parts.push(format!("mode={}", m.name()));
        }
        if !self.open.is_empty() {
            let open: Vec<String> = self.open.iter().map(usize::to_string).collect();
            parts.push(format!("open={}", open.join(",")));
        }
        if let Some(t) = self.threshold.filter(|&t| t > 0.0) {
            parts.push(format!("thr={t}"));
        }
        if let Some(c) = self.camera.filter(|&c| c != Camera::FIT) {
            parts.push(format!(
                "zoom={:.4}&at={:.5},{:.5}",
                c.zoom, c.centre.0, c.centre.1
            ));
        }
        // The input last: it is the long part.
        if let Some(x) = &self.input {
            parts.push(format!("x={}", escape(x)));
        }
        parts.join("&")
    }

    /// Parses a hash (with or without `#`); unknown keys and malformed values are dropped.
    pub fn from_hash(hash: &str) -> Self {
        let hash = hash.strip_prefix('#').unwrap_or(hash);
        let mut v = Self::default();
        let (mut zoom, mut at) = (None::<f64>, None::<(f64, f64)>);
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
                "mode" => v.mode = Mode::from_name(&val),
                "open" => {
                    v.open = val
                        .split(',')
                        .filter_map(|n| n.parse().ok())
                        .take(MAX_OPEN)
                        .collect()
                }
                "thr" => v.threshold = val.parse().ok().filter(|t: &f32| (0.0..=1.0).contains(t)),
                "zoom" => zoom = val.parse().ok().filter(|z: &f64| z.is_finite()),
                "at" => {
                    at = val
                        .split_once(',')
                        .and_then(|(x, y)| Some((x.parse().ok()?, y.parse().ok()?)))
                }
                _ => {}
            }
        }
        if let (Some(zoom), Some(centre)) = (zoom, at) {
            // Checked and clamped onto the drawing as any camera.
            v.camera = Some(Camera::FIT.zoomed(zoom, (0.5, 0.5)).centred_on(centre));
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

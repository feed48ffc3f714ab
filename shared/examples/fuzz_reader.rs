//! A mutation fuzzer for the tree reader: no input may panic `RewardTree::from_json`.
//!
//! ```text
//! cargo run --release -p ddt-core --example fuzz_reader -- [SECONDS] [CORPUS_DIR]
//! cargo run --release -p ddt-core --example fuzz_reader -- minimise [CORPUS_DIR]
//! ```
//! The working corpus lives outside git (default `$DDT_CACHE/fuzz-corpus`, else
//! `~/.cache/ddt/fuzz-corpus`); the repository keeps a small regression set,
//! `shared/fuzz/regressions` (read by `shared/tests/format_errors.rs`), which `minimise`
//! rewrites from a working corpus: the smallest input per distinct error (variant and JSON path),
//! as `cargo fuzz cmin` keeps the smallest input per coverage.
//!
//! Fuzzing starts from the golden fixtures, the regression set and the working corpus, applies
//! byte-level and JSON-aware mutations (truncation, byte flips, splices, number swaps with huge,
//! negative, fractional and overflowing values, array growth and shrinkage, depth changes), and
//! keeps in the corpus every input that produced an error signature (variant + JSON path with
//! indices removed) not seen before. A panic is saved under `shared/fuzz/crashes/` and the
//! fuzzer exits with status 1. Runs single-threaded; prints a summary line every 30 s.
//! `FUZZ_SHOW=1` prints each new signature (with `minimise`: each input's).
#![allow(missing_docs, clippy::unwrap_used)]

use std::collections::HashSet;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use ddt_core::{FormatError, RewardTree};

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        // xorshift64*
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "1e39",
    "-1e39",
    "1e308",
    "4294967296",
    "18446744073709551616",
    "12",
    "13",
    "0.5",
    "-0.0",
    "3",
    "1e-45",
    "[]",
    "null",
    "\"x\"",
    "{}",
];

fn mutate(rng: &mut Rng, input: &[u8], corpus: &[Vec<u8>]) -> Vec<u8> {
    let mut m = input.to_vec();
    for _ in 0..1 + rng.below(4) {
        if m.is_empty() {
            m.push(b'{');
        }
        match rng.below(8) {
            0 => m.truncate(rng.below(m.len())),
            1 => {
                let i = rng.below(m.len());
                m[i] = (rng.next() & 0xff) as u8;
            }
            2 => {
                // Replace a number-like run with a chosen token.
                let i = rng.below(m.len());
                if let Some(start) = (i..m.len()).find(|&k| m[k].is_ascii_digit() || m[k] == b'-') {
                    let end = (start..m.len())
                        .find(|&k| !(m[k].is_ascii_digit() || b".-eE+".contains(&m[k])))
                        .unwrap_or(m.len());
                    let tok = NUMBERS[rng.below(NUMBERS.len())].as_bytes();
                    m.splice(start..end, tok.iter().copied());
                }
            }
            3 => {
                // Duplicate a slice (grows arrays and objects).
                let a = rng.below(m.len());
                let b = (a + rng.below(64)).min(m.len());
                let chunk = m[a..b].to_vec();
                let at = rng.below(m.len());
                m.splice(at..at, chunk);
            }
            4 => {
                // Delete a slice.
                let a = rng.below(m.len());
                let b = (a + rng.below(32)).min(m.len());
                m.drain(a..b);
            }
            5 => {
                // Splice with another corpus entry.
                let other = &corpus[rng.below(corpus.len())];
                let a = rng.below(m.len());
                let b = rng.below(other.len().max(1));
                m.truncate(a);
                m.extend_from_slice(&other[b.min(other.len())..]);
            }
            6 => {
                let keys: &[&[u8]] = &[
                    b"\"depth\": ",
                    b"\"kernel\": ",
                    b"\"stride\": ",
                    b"\"padding\": ",
                    b"\"height\": ",
                    b"\"channels\": ",
                    b"\"out_channels\": ",
                ];
                let key = keys[rng.below(keys.len())];
                if let Some(p) = m.windows(key.len()).position(|w| w == key) {
                    let tok = NUMBERS[rng.below(NUMBERS.len())].as_bytes();
                    let start = p + key.len();
                    let end = (start..m.len())
                        .find(|&k| m[k] == b',' || m[k] == b'}')
                        .unwrap_or(m.len());
                    m.splice(start..end, tok.iter().copied());
                }
            }
            _ => {
                let tokens: &[&[u8]] = &[
                    b"[",
                    b"]",
                    b"{",
                    b"}",
                    b",",
                    b"\"kind\": \"sophisticated\"",
                    b"\"kind\": \"classes\"",
                    b"NaN",
                    b"\\u0000",
                ];
                let t = tokens[rng.below(tokens.len())];
                let at = rng.below(m.len());
                m.splice(at..at, t.iter().copied());
            }
        }
    }
    m
}

fn signature(e: &FormatError) -> String {
    // Variant, JSON path without indices, and the kind of complaint (its first words, without
    // digits or quoted text): coarse enough that the corpus stays small.
    const FIELDS: &[&str] = &[
        "format",
        "version",
        "input",
        "depth",
        "beta",
        "nodes",
        "leaves",
        "metadata",
        "kind",
        "names",
        "display_ranges",
        "channels",
        "height",
        "width",
        "value_range",
        "normalization",
        "mean",
        "std",
        "weights",
        "bias",
        "conv",
        "leaky_relu_slope",
        "out_channels",
        "kernel",
        "stride",
        "padding",
        "rewards",
        "logits",
        "r_min",
        "r_max",
        ".",
    ];
    let strip = |s: &str| {
        s.split('.')
            .map(|seg| {
                let name = seg.split('[').next().unwrap_or("");
                if FIELDS.contains(&name) {
                    name
                } else {
                    "*"
                }
            })
            .fold(Vec::new(), |mut v: Vec<&str>, seg| {
                if v.last() != Some(&seg) && v.len() < 3 {
                    v.push(seg);
                }
                v
            })
            .join(".")
    };
    let words = |s: &str| {
        s.split(['"', '`', ':', '('])
            .next()
            .unwrap_or("")
            .split_whitespace()
            .take(4)
            .collect::<Vec<_>>()
            .join(" ")
    };
    match e {
        FormatError::TooLarge { .. } => "too_large".into(),
        FormatError::Schema { path, message } => format!(
            "schema {} {}",
            strip(path),
            words(message).replace(|c: char| c.is_ascii_digit(), "")
        ),
        FormatError::Invalid { path, expected, .. } => format!(
            "invalid {} {}",
            strip(path),
            words(expected).replace(|c: char| c.is_ascii_digit(), "")
        ),
    }
}

/// The distinct error the regression set keeps one input of: the variant and the JSON path's
/// first two fields (all of `metadata`, free JSON, is one).
fn coarse_signature(e: &FormatError) -> String {
    let fine = signature(e);
    let mut parts = fine.split(' ');
    let variant = parts.next().unwrap_or("");
    let path: Vec<&str> = parts.next().unwrap_or("").split('.').take(2).collect();
    let path = if path.first() == Some(&"metadata") {
        "metadata".to_string()
    } else {
        path.join(".")
    };
    format!("{variant} {path}")
}

/// The working corpus outside git.
fn default_corpus() -> PathBuf {
    let cache = std::env::var_os("DDT_CACHE")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/ddt")))
        .unwrap_or_else(|| PathBuf::from("."));
    cache.join("fuzz-corpus")
}

/// Every file's bytes in `dir`, in name order (an absent directory is empty).
fn read_inputs(dir: &std::path::Path) -> std::io::Result<Vec<(PathBuf, Vec<u8>)>> {
    let mut paths: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(entries) => entries
            .map(|e| e.map(|e| e.path()))
            .collect::<Result<_, _>>()?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(e),
    };
    paths.sort();
    paths
        .into_iter()
        .map(|p| Ok((p.clone(), std::fs::read(&p)?)))
        .collect()
}

/// Rewrites the regression set from the working corpus and the set itself: the smallest input
/// per coarse signature.
fn minimise(root: &std::path::Path, corpus_dir: &std::path::Path) -> std::io::Result<()> {
    let set = root.join("fuzz/regressions");
    let mut inputs = read_inputs(corpus_dir)?;
    inputs.extend(read_inputs(&set)?);
    let total = inputs.len();
    let mut kept: std::collections::BTreeMap<String, Vec<u8>> = Default::default();
    for (_, bytes) in inputs {
        if let Err(e) = RewardTree::from_json(&String::from_utf8_lossy(&bytes)) {
            if std::env::var_os("FUZZ_SHOW").is_some() {
                eprintln!("{}", coarse_signature(&e));
            }
            let slot = kept.entry(coarse_signature(&e)).or_default();
            if slot.is_empty() || bytes.len() < slot.len() {
                *slot = bytes;
            }
        }
    }
    let _ = std::fs::remove_dir_all(&set);
    std::fs::create_dir_all(&set)?;
    for (k, bytes) in kept.values().enumerate() {
        std::fs::write(set.join(format!("error-{:03}.json", k + 1)), bytes)?;
    }
    println!(
        "minimise: {total} inputs, {} distinct errors kept in {}",
        kept.len(),
        set.display()
    );
    Ok(())
}

fn main() -> std::io::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    if args.get(1).map(String::as_str) == Some("minimise") {
        let dir = args.get(2).map_or_else(default_corpus, PathBuf::from);
        return minimise(&root, &dir);
    }
    let seconds: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(60);
    let corpus_dir = args.get(2).map_or_else(default_corpus, PathBuf::from);
    std::fs::create_dir_all(&corpus_dir)?;
    let mut corpus: Vec<Vec<u8>> = Vec::new();
    for dir in [
        root.join("tests/fixtures"),
        root.join("fuzz/regressions"),
        corpus_dir.clone(),
    ] {
        corpus.extend(read_inputs(&dir)?.into_iter().map(|(_, b)| b));
    }
    let mut seen = HashSet::new();
    for c in &corpus {
        if let Err(e) = RewardTree::from_json(&String::from_utf8_lossy(c)) {
            seen.insert(signature(&e));
        }
    }
    std::panic::set_hook(Box::new(|_| {}));
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ seconds);
    let start = Instant::now();
    let mut last_report = Instant::now();
    let (mut runs, mut added) = (0u64, 0usize);
    while start.elapsed() < Duration::from_secs(seconds) {
        let base = corpus[rng.below(corpus.len())].clone();
        let input = mutate(&mut rng, &base, &corpus);
        let text = String::from_utf8_lossy(&input).into_owned();
        runs += 1;
        match std::panic::catch_unwind(|| RewardTree::from_json(&text).map(|t| t.to_json())) {
            Err(_) => {
                let dir = root.join("fuzz/crashes");
                std::fs::create_dir_all(&dir)?;
                let file = dir.join(format!("crash-{runs}.json"));
                std::fs::write(&file, &input)?;
                eprintln!("PANIC on input saved to {}", file.display());
                std::process::exit(1);
            }
            Ok(Err(e)) => {
                if seen.insert(signature(&e)) && input.len() < 200_000 {
                    if std::env::var_os("FUZZ_SHOW").is_some() {
                        eprintln!("{}", signature(&e));
                    }
                    std::fs::write(
                        corpus_dir.join(format!("sig-{:04}.json", seen.len())),
                        &input,
                    )?;
                    corpus.push(input);
                    added += 1;
                }
            }
            Ok(Ok(_)) => {}
        }
        if last_report.elapsed() > Duration::from_secs(30) {
            println!("{:>5.0} s: {runs} inputs, {} error signatures, {added} added to the corpus, no panic", start.elapsed().as_secs_f64(), seen.len());
            last_report = Instant::now();
        }
    }
    println!(
        "done: {runs} inputs in {seconds} s, {} error signatures, {added} added to {}, no panic",
        seen.len(),
        corpus_dir.display()
    );
    Ok(())
}

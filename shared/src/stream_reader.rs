//! A tree file read while it downloads. Reading a depth-12 file (34 MB, 4095 nodes) takes
//! about as long as downloading it in a browser; [`TreeStreamReader`] takes the bytes as they
//! come and parses each node object of the top-level `nodes` array as soon as its bytes are
//! in, so when the last byte is in, only the rest of the file (a few kB) is left to parse. The outcome is exactly [`RewardTree::from_json`]'s: a file that is not split cleanly
//! (a node or the array that fails to parse, no plain `"nodes"` key, invalid UTF-8, another
//! format or version) is read again by `from_json` at the end, so every error message is its.

use crate::format::{NodeSpec, TreeFile, FORMAT_NAME, FORMAT_VERSION, MAX_FILE_BYTES};
use crate::{FormatError, RewardTree};

/// Where the scan of the bytes stands.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Scan {
    /// Before the top-level `"nodes"` key: the nesting depth (1 inside the root object), and
    /// whether the next string at depth 1 is a key.
    Root { depth: usize, expect_key: bool },
    /// Inside a string of the root scan, started at byte `start` (kept for a depth-1 key).
    RootString {
        depth: usize,
        start: usize,
        key: bool,
        escape: bool,
    },
    /// After the `"nodes"` key, before its `:`.
    Colon,
    /// After the `:`, before the array's `[`.
    Open,
    /// In the array, before its first element or its `]`.
    FirstOrClose,
    /// After an element, before `,` or `]`.
    CommaOrClose,
    /// After a `,`, before an element.
    Element,
    /// At a node object's `{` (byte `start`), not yet parsed whole.
    Node { start: usize },
    /// After the array: nothing more to scan.
    Done,
    /// Not split cleanly: [`TreeStreamReader::finish`] reads the whole text.
    GaveUp,
}

/// Reads a tree file from its bytes in chunks; see the module documentation.
#[derive(Debug)]
pub struct TreeStreamReader {
    bytes: Vec<u8>,
    /// Bytes scanned so far.
    at: usize,
    scan: Scan,
    nodes: Vec<NodeSpec>,
    /// The bytes after the current node's `{` when it was last found cut off (0: not tried).
    tried: usize,
    /// The `nodes` array's brackets, once both are found.
    open: usize,
    close: usize,
}

impl Default for TreeStreamReader {
    fn default() -> Self {
        Self::new(0)
    }
}

/// JSON's whitespace (and nothing else: the scan accepts what serde_json accepts).
fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\n' | b'\r' | b'\t')
}

impl TreeStreamReader {
    /// A reader expecting about `size_hint` bytes (reserved up to the format's bound).
    pub fn new(size_hint: usize) -> Self {
        Self {
            bytes: Vec::with_capacity(size_hint.min(MAX_FILE_BYTES)),
            at: 0,
            scan: Scan::Root {
                depth: 0,
                expect_key: false,
            },
            nodes: Vec::new(),
            tried: 0,
            open: 0,
            close: 0,
        }
    }

    /// Takes the next bytes of the file, parsing the nodes they complete; refuses a file
    /// growing past the format's bound (as `from_json` refuses its text).
    pub fn push(&mut self, chunk: &[u8]) -> Result<(), FormatError> {
        let found = self.bytes.len().saturating_add(chunk.len());
        if found > MAX_FILE_BYTES {
            return Err(FormatError::TooLarge {
                found,
                limit: MAX_FILE_BYTES,
            });
        }
        self.bytes.extend_from_slice(chunk);
        self.advance(false);
        Ok(())
    }

    /// Scans and parses as far as the bytes go (`all`: they are all there).
    fn advance(&mut self, all: bool) {
        while self.at < self.bytes.len() {
            match self.scan {
                Scan::Done | Scan::GaveUp => break,
                Scan::Node { start } => {
                    if !self.parse_node(start, all) {
                        break;
                    }
                }
                _ => {
                    self.scan = self.step(self.bytes[self.at]);
                    self.at += 1;
                }
            }
        }
    }

    /// Parses the node object at `start` if its bytes are all there (serde_json says where it
    /// ends, or that the text ended first); `false` to wait for more bytes. A node cut by the
    /// end of a chunk is tried again once the bytes after `start` have doubled (or `all` are
    /// in), so however the file is chunked each byte is parsed a bounded number of times.
    fn parse_node(&mut self, start: usize, all: bool) -> bool {
        let available = self.bytes.len() - start;
        if !all && available < 2 * self.tried {
            return false;
        }
        let mut values =
            serde_json::Deserializer::from_slice(&self.bytes[start..]).into_iter::<NodeSpec>();
        match values.next() {
            Some(Ok(node)) => {
                self.at = start + values.byte_offset();
                self.nodes.push(node);
                self.tried = 0;
                self.scan = Scan::CommaOrClose;
                true
            }
            Some(Err(e)) if e.is_eof() && !all => {
                self.tried = available;
                false
            }
            _ => {
                self.scan = Scan::GaveUp;
                false
            }
        }
    }

    /// The scan's next state after byte `b` (at `self.at`), outside node objects.
    fn step(&mut self, b: u8) -> Scan {
        let at = self.at;
        match self.scan {
            Scan::Root { depth, expect_key } => root_step(depth, expect_key, b, at),
            Scan::RootString {
                depth,
                start,
                key,
                escape,
            } => {
                let string = |escape| Scan::RootString {
                    depth,
                    start,
                    key,
                    escape,
                };
                match b {
                    _ if escape => string(false),
                    b'\\' => string(true),
                    b'"' if key && &self.bytes[start + 1..at] == b"nodes" => Scan::Colon,
                    b'"' => Scan::Root {
                        depth,
                        expect_key: false,
                    },
                    _ => string(false),
                }
            }
            _ if is_space(b) => self.scan,
            Scan::Colon if b == b':' => Scan::Open,
            Scan::Open if b == b'[' => {
                self.open = at;
                Scan::FirstOrClose
            }
            Scan::FirstOrClose | Scan::CommaOrClose if b == b']' => {
                self.close = at;
                Scan::Done
            }
            Scan::CommaOrClose if b == b',' => Scan::Element,
            Scan::FirstOrClose | Scan::Element if b == b'{' => Scan::Node { start: at },
            _ => Scan::GaveUp,
        }
    }

    /// Nodes parsed so far (all of them, once the array has closed and the scan went well).
    pub fn nodes_read(&self) -> usize {
        self.nodes.len()
    }

    /// The tree, or `from_json`'s message for the whole text.
    pub fn finish(mut self) -> Result<RewardTree, FormatError> {
        self.advance(true);
        if let Some(tree) = self.assemble() {
            return Ok(tree);
        }
        RewardTree::from_json(&String::from_utf8_lossy(&self.bytes))
    }

    /// The file around the `nodes` array (read as an empty one) with the parsed nodes put in;
    /// `None` where `from_json` must read the whole text instead.
    fn assemble(&mut self) -> Option<RewardTree> {
        if self.scan != Scan::Done {
            return None;
        }
        std::str::from_utf8(&self.bytes).ok()?;
        let mut rest = Vec::with_capacity(self.bytes.len() - (self.close - self.open) + 1);
        rest.extend_from_slice(&self.bytes[..self.open]);
        rest.extend_from_slice(b"[]");
        rest.extend_from_slice(&self.bytes[self.close + 1..]);
        let mut spec: TreeFile = serde_json::from_slice(&rest).ok()?;
        if spec.format != FORMAT_NAME || spec.version != FORMAT_VERSION || !spec.nodes.is_empty() {
            return None;
        }
        spec.nodes = std::mem::take(&mut self.nodes);
        RewardTree::from_file(spec).ok()
    }
}

/// The root scan's step: nesting, strings (a depth-1 string after `{` or `,` is a key).
fn root_step(depth: usize, expect_key: bool, b: u8, at: usize) -> Scan {
    match b {
        b'"' => Scan::RootString {
            depth,
            start: at,
            key: depth == 1 && expect_key,
            escape: false,
        },
        // The root must be an object.
        b'[' if depth == 0 => Scan::GaveUp,
        b'{' | b'[' => Scan::Root {
            depth: depth + 1,
            expect_key: depth == 0,
        },
        b'}' | b']' => match depth.checked_sub(1) {
            Some(d) if d > 0 => Scan::Root {
                depth: d,
                expect_key: false,
            },
            // The root closed without a `nodes` key, or a stray bracket.
            _ => Scan::GaveUp,
        },
        b',' => Scan::Root {
            depth,
            expect_key: depth == 1,
        },
        _ => Scan::Root { depth, expect_key },
    }
}

#[cfg(test)]
mod tests {
    use super::TreeStreamReader;

    #[test]
    fn valid_files_are_put_together_from_their_streamed_nodes() {
        for text in [
            include_str!("../tests/fixtures/cartpole_depth2_crl.json"),
            include_str!("../tests/fixtures/image_depth1_sophisticated.json"),
        ] {
            for chunk in [1, 13, text.len()] {
                let mut reader = TreeStreamReader::new(0);
                for part in text.as_bytes().chunks(chunk) {
                    reader.push(part).unwrap();
                }
                reader.advance(true);
                let tree = reader.assemble().expect("split cleanly, not read again");
                let whole = crate::RewardTree::from_json(text).unwrap();
                assert_eq!(tree.spec(), whole.spec());
            }
        }
    }
}

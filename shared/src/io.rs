//! Reading and writing tree files (native only; the browser reads text it was handed).

use std::io::Write;
use std::path::Path;

use crate::error::TreeFileError;
use crate::format::MAX_FILE_BYTES;
use crate::tree::RewardTree;
use crate::FormatError;

/// Reads and validates a tree file; the size is checked before the file is read.
pub fn read_tree_file(path: &Path) -> Result<RewardTree, TreeFileError> {
    let io = |source| TreeFileError::Io {
        file: path.to_path_buf(),
        source,
    };
    let len = std::fs::metadata(path).map_err(io)?.len();
    if len > MAX_FILE_BYTES as u64 {
        return Err(TreeFileError::Format {
            file: path.to_path_buf(),
            source: FormatError::TooLarge {
                found: usize::try_from(len).unwrap_or(usize::MAX),
                limit: MAX_FILE_BYTES,
            },
        });
    }
    let text = std::fs::read_to_string(path).map_err(io)?;
    RewardTree::from_json(&text).map_err(|source| TreeFileError::Format {
        file: path.to_path_buf(),
        source,
    })
}

/// Writes a tree atomically: to a temporary file beside `path`, flushed, then renamed over it,
/// so an earlier file at `path` stays intact if anything fails.
pub fn write_tree_file(path: &Path, tree: &RewardTree) -> Result<(), TreeFileError> {
    write_atomic(path, tree.to_json().as_bytes()).map_err(|source| TreeFileError::Io {
        file: path.to_path_buf(),
        source,
    })
}

/// Writes bytes to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

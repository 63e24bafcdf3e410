//! Output files appear whole or not at all.
//!
//! A full disk, a file-size limit or a crash in the middle of a write used to leave a truncated
//! file under the final name (report I1), which a later `analyze` or `fit` could read as if it
//! were complete. Every writer of the command line goes through [`write_atomic`]: it writes to a
//! temporary name in the same directory (so the rename cannot cross file systems) and renames it
//! onto the final name only after the writer succeeded and the data reached the disk. On
//! failure the temporary file is removed and a file already under the final name is left as it
//! was.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A temporary name beside `path`: hidden, unique per process and call, with `path`'s extension
/// kept last so that writers that choose their format by extension (PNG, SVG) still do.
fn temp_path(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    path.with_file_name(format!(".{stem}.tmp-{}-{n}{ext}", std::process::id()))
}

/// Writes `path` through a temporary file: `write` gets the temporary path and writes the whole
/// file there; on `Ok` the file is synced and renamed onto `path`; on `Err` (of `write`, the
/// sync or the rename) the temporary file is removed and the error is returned, with the final
/// name when the failure is the sync or the rename.
///
/// The caller creates the directory and names `path` in its own error messages.
pub fn write_atomic<T>(path: &Path, write: impl FnOnce(&Path) -> Result<T, String>) -> Result<T, String> {
    let tmp = temp_path(path);
    let result = write(&tmp).and_then(|value| {
        // fsync before the rename, so that a crash cannot leave the final name pointing at
        // data still in the page cache (a zero-length file after reboot on some file systems).
        std::fs::File::open(&tmp)
            .and_then(|f| f.sync_all())
            .map_err(|e| format!("cannot write '{}': {e}", path.display()))?;
        std::fs::rename(&tmp, path).map_err(|e| format!("cannot write '{}': {e}", path.display()))?;
        Ok(value)
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("airloop-atomic-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn entries(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_failed_write_leaves_neither_a_partial_file_nor_a_temporary_one() {
        let d = dir("fail");
        let path = d.join("out.csv");
        let e = write_atomic(&path, |tmp| {
            std::fs::write(tmp, "t_s,p\n0,1\n0.1,8.").unwrap(); // half the file, then the disk is full
            Err::<(), _>("No space left on device".to_string())
        })
        .unwrap_err();
        assert!(e.contains("No space left"), "{e}");
        assert!(entries(&d).is_empty(), "{:?}", entries(&d));
    }

    #[test]
    fn a_failed_write_keeps_the_previous_file_and_a_good_one_replaces_it() {
        let d = dir("keep");
        let path = d.join("out.svg");
        std::fs::write(&path, "old").unwrap();
        let _ = write_atomic(&path, |tmp| {
            assert_eq!(tmp.extension().unwrap(), "svg", "the format is chosen by extension");
            std::fs::write(tmp, "ne").unwrap();
            Err::<(), _>("full".into())
        });
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        write_atomic(&path, |tmp| std::fs::write(tmp, "new").map_err(|e| e.to_string())).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new");
        assert_eq!(entries(&d), vec!["out.svg".to_string()]);
    }
}

//! Atomic file writes: write a temporary file beside the target, flush and
//! sync it, then rename it over the target, so readers never see a
//! half-written file and a failed write leaves nothing behind.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::IoError;

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Write `path` atomically. `write` gets a buffered writer on a temporary
/// file `.<name>.tmp-<pid>-<n>` in the same directory; when it returns `Ok`
/// the file is flushed, synced and renamed over `path`. On any error the
/// temporary file is removed and `path` is left as it was.
pub fn write_atomic<F>(path: &Path, write: F) -> Result<(), IoError>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let shown = path.display().to_string();
    let Some(name) = path.file_name() else {
        return Err(IoError::Bad {
            file: shown,
            line: 1,
            col: 1,
            column: None,
            message: "the output path has no file name".into(),
            hint: Some("give a path that ends in a file name, e.g. out/tags.csv".into()),
        });
    };
    if path.is_dir() {
        return Err(IoError::IsDirectory { file: shown });
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => Path::new(".").to_path_buf(),
    };
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = dir.join(format!(
        ".{}.tmp-{}-{n}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| -> Result<(), IoError> {
        let file = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| IoError::io(tmp.display().to_string(), "create", e))?;
        let mut w = BufWriter::with_capacity(1 << 16, file);
        write(&mut w).map_err(|e| IoError::io(shown.clone(), "write", e))?;
        let file = w
            .into_inner()
            .map_err(|e| IoError::io(shown.clone(), "write", e.into_error()))?;
        file.sync_all()
            .map_err(|e| IoError::io(shown.clone(), "sync", e))?;
        drop(file);
        fs::rename(&tmp, path).map_err(|e| IoError::io(shown.clone(), "rename", e))
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// `std::fs::create_dir_all` with an error that names the directory.
pub fn create_dir_all(path: &Path) -> Result<(), IoError> {
    if path.is_file() {
        return Err(IoError::NotADirectory {
            file: path.display().to_string(),
        });
    }
    fs::create_dir_all(path)
        .map_err(|e| IoError::io(path.display().to_string(), "create directory", e))
}

/// Write a set of files into the folder `out` (created if needed), all or
/// nothing: every file is written and synced into a staging folder inside
/// `out` first, and only when all are complete are they renamed into place.
/// On failure no target file is touched and the staging folder is removed.
pub fn write_files(out: &Path, files: &[(&str, &[u8])]) -> Result<(), IoError> {
    create_dir_all(out)?;
    for (name, _) in files {
        let target = out.join(name);
        if target.is_dir() {
            return Err(IoError::IsDirectory {
                file: target.display().to_string(),
            });
        }
    }
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let stage = out.join(format!(".tagtwin-stage-{}-{n}", std::process::id()));
    create_dir_all(&stage)?;
    let result = (|| -> Result<(), IoError> {
        for (name, bytes) in files {
            write_atomic(&stage.join(name), |w| w.write_all(bytes))?;
        }
        for (name, _) in files {
            let target = out.join(name);
            fs::rename(stage.join(name), &target)
                .map_err(|e| IoError::io(target.display().to_string(), "rename", e))?;
        }
        Ok(())
    })();
    let _ = fs::remove_dir_all(&stage);
    result
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn write_files_places_all_or_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("twin");
        write_files(&out, &[("a.txt", b"one"), ("b.txt", b"two")]).unwrap();
        assert_eq!(fs::read(out.join("b.txt")).unwrap(), b"two");
        // A folder in the way of the second file: the first keeps its old
        // content and no staging folder is left.
        fs::create_dir(out.join("c.txt")).unwrap();
        let e = write_files(&out, &[("a.txt", b"new"), ("c.txt", b"x")]).unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        assert_eq!(fs::read(out.join("a.txt")).unwrap(), b"one");
        let left: Vec<_> = fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left.len(), 3, "{left:?}");
    }
}

//! Atomic file writes: write a temporary file beside the target, flush and
//! sync it, then rename it over the target, so readers never see a
//! half-written file and a failed write leaves nothing behind; and the same
//! for whole folders ([`write_dir`], [`write_files`]): stage a sibling
//! folder, sync it, rename it into place, sync the parent.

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
/// nothing, through [`write_dir`]: the files (names may hold `/`) are
/// written into a staging folder beside `out`, which replaces `out` once
/// every one is complete. Other files already in `out` are kept. On
/// failure `out` is left as it was and no staging folder remains.
pub fn write_files(out: &Path, files: &[(&str, &[u8])]) -> Result<(), IoError> {
    write_dir(out, &[], |stage| {
        for (name, bytes) in files {
            let path = stage.join(name);
            if let Some(parent) = path.parent() {
                create_dir_all(parent)?;
            }
            write_atomic(&path, |w| w.write_all(bytes))?;
        }
        Ok(())
    })
}

/// Fill the folder `out` all or nothing. `fill` writes the new content into
/// an empty staging folder `.<name>.tagtwin-stage-<pid>-<n>` beside `out`
/// (on the same file system). When it returns `Ok`, the entries of an
/// existing `out` that the staging folder lacks are hard-linked into it
/// (copied where links are refused; folders merged entry by entry, except
/// the top-level folders named in `replace`, which the new content replaces
/// whole), every folder of the stage is synced, and the stage is renamed
/// onto `out`; then the parent folder is synced.
///
/// When `out` does not exist or is empty that is one rename. Otherwise
/// `out` is first renamed to a sibling `.<name>.tagtwin-old-<pid>-<n>`,
/// which is removed after the swap: a crash between the two renames leaves
/// both complete folders beside `out`, never a mix of old and new files.
///
/// A file of the new content where `out` has a folder (or a folder where
/// `out` has a file) is an error before anything is moved. On any error
/// `out` is left as it was and the staging folder is removed.
pub fn write_dir<T, E, F>(out: &Path, replace: &[&str], fill: F) -> Result<T, E>
where
    E: From<IoError>,
    F: FnOnce(&Path) -> Result<T, E>,
{
    let shown = out.display().to_string();
    if out.exists() && !out.is_dir() {
        return Err(IoError::NotADirectory { file: shown }.into());
    }
    let Some(name) = out.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return Err(IoError::Bad {
            file: shown,
            line: 1,
            col: 1,
            column: None,
            message: "the output folder has no name".into(),
            hint: Some("give a folder path that ends in a name, e.g. out/dataset".into()),
        }
        .into());
    };
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => Path::new(".").to_path_buf(),
    };
    create_dir_all(&parent)?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let pid = std::process::id();
    let stage = parent.join(format!(".{name}.tagtwin-stage-{pid}-{n}"));
    let old = parent.join(format!(".{name}.tagtwin-old-{pid}-{n}"));
    fs::create_dir(&stage)
        .map_err(|e| IoError::io(stage.display().to_string(), "create directory", e))?;
    let result = fill(&stage).and_then(|value| {
        commit_dir(&stage, out, &old, &parent, replace)?;
        Ok(value)
    });
    if result.is_err() {
        let _ = fs::remove_dir_all(&stage);
    }
    result
}

/// The commit of [`write_dir`]: merge the old entries in, sync, swap.
fn commit_dir(
    stage: &Path,
    out: &Path,
    old: &Path,
    parent: &Path,
    replace: &[&str],
) -> Result<(), IoError> {
    let existing = out.is_dir();
    let mut non_empty = false;
    if existing {
        check_conflicts(out, stage)?;
        non_empty = merge_old(out, stage, replace, true)?;
    }
    sync_tree(stage)?;
    let swap = |from: &Path, to: &Path| {
        fs::rename(from, to).map_err(|e| IoError::io(to.display().to_string(), "rename", e))
    };
    if non_empty {
        swap(out, old)?;
        if let Err(e) = swap(stage, out) {
            let _ = fs::rename(old, out);
            return Err(e);
        }
    } else {
        // Absent or empty: rename(2) replaces an empty folder.
        swap(stage, out)?;
    }
    sync_dir(parent)?;
    if non_empty {
        // The new folder is complete and in place; the old one holds only
        // links to files that were kept and the replaced files.
        let _ = fs::remove_dir_all(old);
    }
    Ok(())
}

/// A file of the new content where the old has a folder, or the reverse.
fn check_conflicts(old: &Path, new: &Path) -> Result<(), IoError> {
    for entry in read_dir(new)? {
        let target = old.join(entry.file_name());
        let Ok(meta) = fs::symlink_metadata(&target) else {
            continue;
        };
        let new_is_dir = entry.file_type().map(|t| t.is_dir()).unwrap_or(false);
        match (new_is_dir, meta.is_dir()) {
            (false, true) => {
                return Err(IoError::IsDirectory {
                    file: target.display().to_string(),
                });
            }
            (true, false) => {
                return Err(IoError::NotADirectory {
                    file: target.display().to_string(),
                });
            }
            (true, true) => check_conflicts(&target, &entry.path())?,
            (false, false) => {}
        }
    }
    Ok(())
}

/// Link (or copy) into `new` every entry of `old` it lacks, merging
/// folders present in both (except, at the top, those in `replace`).
/// Returns whether `old` had any entry.
fn merge_old(old: &Path, new: &Path, replace: &[&str], top: bool) -> Result<bool, IoError> {
    let mut any = false;
    for entry in read_dir(old)? {
        any = true;
        let name = entry.file_name();
        let (from, to) = (entry.path(), new.join(&name));
        let is_dir = entry.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if to.symlink_metadata().is_ok() {
            let replaced = top && replace.iter().any(|r| name == std::ffi::OsStr::new(r));
            if is_dir && to.is_dir() && !replaced {
                merge_old(&from, &to, replace, false)?;
            }
        } else if is_dir {
            fs::create_dir(&to)
                .map_err(|e| IoError::io(to.display().to_string(), "create directory", e))?;
            merge_old(&from, &to, replace, false)?;
        } else if fs::hard_link(&from, &to).is_err() {
            fs::copy(&from, &to).map_err(|e| IoError::io(to.display().to_string(), "copy", e))?;
        }
    }
    Ok(any)
}

fn read_dir(dir: &Path) -> Result<Vec<fs::DirEntry>, IoError> {
    let shown = || dir.display().to_string();
    fs::read_dir(dir)
        .map_err(|e| IoError::io(shown(), "read directory", e))?
        .map(|e| e.map_err(|e| IoError::io(shown(), "read directory", e)))
        .collect()
}

/// Sync every folder of a tree (its files were synced when written).
fn sync_tree(dir: &Path) -> Result<(), IoError> {
    for entry in read_dir(dir)? {
        if entry.file_type().map(|t| t.is_dir()).unwrap_or(false) {
            sync_tree(&entry.path())?;
        }
    }
    sync_dir(dir)
}

/// Sync a folder's entries to disk (a no-op where folders cannot be
/// opened, as on Windows).
fn sync_dir(dir: &Path) -> Result<(), IoError> {
    #[cfg(unix)]
    fs::File::open(dir)
        .and_then(|f| f.sync_all())
        .map_err(|e| IoError::io(dir.display().to_string(), "sync", e))?;
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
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

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn write_files_failing_mid_way_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("twin");
        // The second file cannot be written (its folder is the first file):
        // no destination folder, no staging folder.
        let e = write_files(&out, &[("a.txt", b"one"), ("a.txt/b.txt", b"two")]).unwrap_err();
        assert!(e.to_string().contains("a.txt"), "{e}");
        assert!(!out.exists());
        assert_eq!(names(dir.path()), Vec::<String>::new());
        // Into an existing folder: the old files stay as they were.
        write_files(&out, &[("a.txt", b"one"), ("sub/c.txt", b"three")]).unwrap();
        let e = write_files(&out, &[("a.txt", b"new"), ("a.txt/b.txt", b"x")]).unwrap_err();
        assert!(e.to_string().contains("a.txt"), "{e}");
        assert_eq!(fs::read(out.join("a.txt")).unwrap(), b"one");
        assert_eq!(names(dir.path()), vec!["twin".to_string()]);
        assert_eq!(names(&out), vec!["a.txt".to_string(), "sub".to_string()]);
    }

    #[test]
    fn write_dir_keeps_other_files_and_replaces_named_folders() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("d");
        write_files(
            &out,
            &[
                ("keep.txt", b"k"),
                ("frames/1.png", b"1"),
                ("frames/2.png", b"2"),
            ],
        )
        .unwrap();
        write_dir(&out, &["frames"], |stage| -> Result<(), IoError> {
            write_atomic(&stage.join("new.txt"), |w| w.write_all(b"n"))?;
            create_dir_all(&stage.join("frames"))?;
            write_atomic(&stage.join("frames/1.png"), |w| w.write_all(b"one"))
        })
        .unwrap();
        assert_eq!(names(&out), vec!["frames", "keep.txt", "new.txt"]);
        assert_eq!(names(&out.join("frames")), vec!["1.png"]);
        assert_eq!(fs::read(out.join("frames/1.png")).unwrap(), b"one");
        assert_eq!(fs::read(out.join("keep.txt")).unwrap(), b"k");
        assert_eq!(names(dir.path()), vec!["d".to_string()]);
    }
}

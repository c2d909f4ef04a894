//! Multi-file outputs published as one unit: a folder is filled in a
//! staging sibling `.<name>.tagtwin-stage-<pid>-<n>`, synced, and swapped
//! in with one rename (on Linux an atomic exchange, so `out` is wholly the
//! old output or wholly the new at every instant), then the parent folder
//! is synced. Writers take a lock (an advisory lock on
//! the parent folder) around the swap, so concurrent runs
//! publish one after the other, each whole. Staging and old folders left
//! by killed writers are cleaned on the next publish into the same place
//! (an old folder is put back when `out` itself is missing).

use std::fs;
use std::path::Path;

use crate::atomic::{
    TempPath, create_dir_all, next_id, pid_alive, pid_in, publishing, write_atomic,
};
use crate::error::IoError;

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
/// (on the same file system). When it returns `Ok`, under the parent folder's lock,
/// the entries of an existing `out` that the staging folder lacks are
/// hard-linked into it (copied where links are refused; folders merged
/// entry by entry, except the top-level folders named in `replace`, which
/// the new content replaces whole), every folder of the stage is synced,
/// and the stage is swapped onto `out`; then the parent folder is synced
/// and the old content removed.
///
/// The swap is one `renameat2(RENAME_EXCHANGE)` on Linux. Where that is not
/// supported `out` is first renamed to a sibling `.<name>.tagtwin-old-<pid>-<n>`
/// and the stage renamed onto `out`: a crash between the two leaves the old
/// folder complete beside it, which the next publish puts back.
///
/// A file of the new content where `out` has a folder (or a folder where
/// `out` has a file) is an error before anything is moved. On any error
/// `out` is left as it was (not created when it did not exist) and the
/// staging folder is removed.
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
    let pid = std::process::id();
    let n = next_id();
    let stage = TempPath::new(parent.join(format!(".{name}.tagtwin-stage-{pid}-{n}")));
    fs::create_dir(stage.path())
        .map_err(|e| IoError::io(shown.clone(), "create a staging folder beside it", e))?;
    let value = fill(stage.path())?;
    let lock = lock_out(&parent, &shown)?;
    sweep_stale(&parent, &name, out);
    let old = parent.join(format!(".{name}.tagtwin-old-{pid}-{n}"));
    commit_dir(stage.path(), out, &old, &parent, replace)?;
    // After an exchange the stage holds the old content: dropping it
    // removes it.
    drop(stage);
    drop(lock);
    Ok(value)
}

/// Take the lock of the folders in `parent` (an advisory lock on the parent
/// folder itself, so no lock file is left behind; waits for another
/// writer's swap to finish). Where folders cannot be opened (Windows) there
/// is no lock.
fn lock_out(parent: &Path, shown: &str) -> Result<Option<fs::File>, IoError> {
    #[cfg(unix)]
    {
        let dir = fs::File::open(parent)
            .map_err(|e| IoError::io(shown.to_string(), "open the folder that holds it", e))?;
        dir.lock()
            .map_err(|e| IoError::io(shown.to_string(), "lock", e))?;
        Ok(Some(dir))
    }
    #[cfg(not(unix))]
    {
        let _ = (parent, shown);
        Ok(None)
    }
}

/// Remove the staging and old folders of `name` left in `parent` by
/// writers that no longer run; an old folder is put back when `out` is
/// missing (a crash between the two renames of a swap).
fn sweep_stale(parent: &Path, name: &str, out: &Path) {
    let Ok(entries) = fs::read_dir(parent) else {
        return;
    };
    let stage_prefix = format!(".{name}.tagtwin-stage-");
    let old_prefix = format!(".{name}.tagtwin-old-");
    let mut entries: Vec<_> = entries.flatten().collect();
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let file = e.file_name().to_string_lossy().into_owned();
        if let Some(pid) = pid_in(&file, &stage_prefix) {
            if !pid_alive(pid) {
                let _ = fs::remove_dir_all(e.path());
            }
        } else if let Some(pid) = pid_in(&file, &old_prefix)
            && !pid_alive(pid)
        {
            if out.symlink_metadata().is_err() {
                let _ = fs::rename(e.path(), out);
            } else {
                let _ = fs::remove_dir_all(e.path());
            }
        }
    }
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
    let held = publishing();
    if !existing {
        swap(stage, out)?;
    } else if !exchange(stage, out) {
        if non_empty {
            swap(out, old)?;
            if let Err(e) = swap(stage, out) {
                let _ = fs::rename(old, out);
                return Err(e);
            }
        } else {
            // Empty: rename(2) replaces an empty folder.
            swap(stage, out)?;
        }
    }
    drop(held);
    sync_dir(parent)?;
    if non_empty {
        // The new folder is complete and in place; the old one holds only
        // links to files that were kept and the replaced files.
        let _ = fs::remove_dir_all(old);
    }
    Ok(())
}

/// Swap two folders in one atomic step; false where unsupported.
fn exchange(a: &Path, b: &Path) -> bool {
    #[cfg(any(target_os = "linux", target_os = "android"))]
    {
        use rustix::fs::{CWD, RenameFlags, renameat_with};
        renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE).is_ok()
    }
    #[cfg(not(any(target_os = "linux", target_os = "android")))]
    {
        let _ = (a, b);
        false
    }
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

    pub(super) fn names(dir: &Path) -> Vec<String> {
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

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod publish_tests {
    use super::tests::names;
    use super::*;

    #[test]
    fn killed_writers_leftovers_are_cleaned_or_put_back() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("twin");
        // A dead writer's stage, and its old folder with `out` missing (a
        // kill between the two renames of a swap).
        let stage = dir.path().join(".twin.tagtwin-stage-2147483632-0");
        let old = dir.path().join(".twin.tagtwin-old-2147483632-0");
        fs::create_dir(&stage).unwrap();
        fs::write(stage.join("a.txt"), "half").unwrap();
        fs::create_dir(&old).unwrap();
        fs::write(old.join("a.txt"), "old").unwrap();
        fs::write(old.join("keep.txt"), "k").unwrap();
        write_files(&out, &[("a.txt", b"new")]).unwrap();
        assert_eq!(names(dir.path()), vec!["twin"]);
        // The old folder was put back, then the new content published over it.
        assert_eq!(names(&out), vec!["a.txt", "keep.txt"]);
        assert_eq!(fs::read(out.join("a.txt")).unwrap(), b"new");
    }

    #[test]
    fn concurrent_writers_publish_whole_outputs() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("twin");
        std::thread::scope(|s| {
            for t in 0..4u8 {
                let out = &out;
                s.spawn(move || {
                    for _ in 0..10 {
                        let v = [t; 64];
                        write_files(out, &[("a", &v), ("b", &v), ("c/d", &v)]).unwrap();
                        // Three reads are three moments: a reader that
                        // wants one version holds the writers' lock (shared)
                        // across them, as a writer's swap holds it
                        // (exclusive). Without it another writer's swap can
                        // land between two reads (seen once in CI under load).
                        let lock = fs::File::open(out.parent().unwrap()).unwrap();
                        lock.lock_shared().unwrap();
                        let a = fs::read(out.join("a")).unwrap();
                        let b = fs::read(out.join("b")).unwrap();
                        let d = fs::read(out.join("c/d")).unwrap();
                        drop(lock);
                        assert!(a == b && b == d, "mixed output");
                    }
                });
            }
        });
        assert_eq!(names(dir.path()), vec!["twin"]);
    }

    #[test]
    fn a_failed_fill_creates_no_folder() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("new");
        let r: Result<(), IoError> = write_dir(&out, &[], |_| {
            Err(IoError::io("x", "write", std::io::Error::other("boom")))
        });
        assert!(r.is_err());
        assert_eq!(names(dir.path()), Vec::<String>::new());
    }
}

//! Atomic file writes: write a temporary file beside the target, flush and
//! sync it, then rename it over the target, so readers never see a
//! half-written file and a failed write leaves nothing behind. Whole
//! folders are published the same way by [`crate::publish`].
//!
//! What the target is decides how it is written ([`write_atomic`]): `-` is
//! standard output; a symbolic link is followed and its target written; a
//! FIFO, a character or block device or a socket is written through (opened
//! and written in place, never replaced by a regular file); anything else
//! gets the temporary file and the rename.
//!
//! Every temporary file and staging folder in flight is registered, so that
//! an interrupted run can remove them ([`interrupt`]) and a killed one's
//! are removed by the next run writing into the same place (their names
//! carry the writer's process id; [`pid_alive`] tells whether it still runs).

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};

use crate::error::IoError;

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Temporary files and staging folders of this process not yet renamed
/// into place or removed.
static IN_FLIGHT: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Held while a rename publishes something, so an interrupt never lands
/// between the two renames of a folder swap.
static PUBLISHING: Mutex<()> = Mutex::new(());

/// Folders already swept of stale temporary files by this process.
static SWEPT: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn lock<T>(m: &'static Mutex<T>) -> MutexGuard<'static, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// A fresh number for a temporary name (unique within the process).
pub(crate) fn next_id() -> u64 {
    COUNTER.fetch_add(1, Ordering::Relaxed)
}

/// A temporary path (file or folder) that is removed when dropped unless it
/// was [`kept`](TempPath::keep); registered for [`interrupt`] meanwhile.
#[derive(Debug)]
pub(crate) struct TempPath {
    path: PathBuf,
    armed: bool,
}

impl TempPath {
    /// Register `path` (not yet created).
    pub(crate) fn new(path: PathBuf) -> Self {
        lock(&IN_FLIGHT).push(path.clone());
        TempPath { path, armed: true }
    }

    /// The path.
    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// It was renamed into place: do not remove it.
    pub(crate) fn keep(mut self) {
        self.armed = false;
    }
}

impl Drop for TempPath {
    fn drop(&mut self) {
        if self.armed {
            remove_any(&self.path);
        }
        lock(&IN_FLIGHT).retain(|p| p != &self.path);
    }
}

fn remove_any(path: &Path) {
    match fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => {
            let _ = fs::remove_dir_all(path);
        }
        Ok(_) => {
            let _ = fs::remove_file(path);
        }
        Err(_) => {}
    }
}

/// Hold off every publishing rename for the rest of the process and remove
/// the temporary files and staging folders in flight. For a SIGINT handler:
/// call it, then exit (130). It waits for a folder swap under way to finish,
/// so what is in place is wholly the old output or wholly the new.
pub fn interrupt() -> MutexGuard<'static, ()> {
    let guard = lock(&PUBLISHING);
    for p in lock(&IN_FLIGHT).drain(..) {
        remove_any(&p);
    }
    guard
}

/// The guard a publishing rename holds (see [`interrupt`]).
pub(crate) fn publishing() -> MutexGuard<'static, ()> {
    lock(&PUBLISHING)
}

/// Whether the process `pid` still runs (unknown counts as running, so
/// nothing of a live writer is ever removed).
pub fn pid_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    #[cfg(unix)]
    {
        let Ok(raw) = i32::try_from(pid) else {
            return true;
        };
        match rustix::process::Pid::from_raw(raw) {
            Some(p) => !matches!(
                rustix::process::test_kill_process(p),
                Err(rustix::io::Errno::SRCH)
            ),
            None => true,
        }
    }
    #[cfg(not(unix))]
    {
        true
    }
}

/// The process id in a temporary name `<prefix><pid>-<n>`, if it is one.
pub(crate) fn pid_in(name: &str, prefix: &str) -> Option<u32> {
    let rest = name.strip_prefix(prefix)?;
    let (pid, n) = rest.split_once('-')?;
    n.parse::<u64>().ok()?;
    pid.parse().ok()
}

/// Remove the temporary files `.<name>.tmp-<pid>-<n>` in `dir` left by
/// writers that no longer run (once per folder per process).
fn sweep_stale_temps(dir: &Path) {
    {
        let mut swept = lock(&SWEPT);
        if swept.iter().any(|d| d == dir) {
            return;
        }
        swept.push(dir.to_path_buf());
    }
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(i) = name.rfind(".tmp-") else {
            continue;
        };
        if !name.starts_with('.') {
            continue;
        }
        if let Some(pid) = pid_in(&name[i..], ".tmp-")
            && !pid_alive(pid)
        {
            remove_any(&e.path());
        }
    }
}

/// What a path to be written is.
enum Target {
    /// Standard output (`-`).
    Stdout,
    /// Written in place: a FIFO, a device or a socket.
    Through(PathBuf),
    /// A regular file (or nothing yet): temporary file and rename.
    Replace(PathBuf),
}

/// Follow symbolic links (a dangling link names the file to create).
fn target_of(path: &Path) -> Result<Target, IoError> {
    if path.as_os_str() == "-" {
        return Ok(Target::Stdout);
    }
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        let Ok(meta) = fs::symlink_metadata(&p) else {
            return Ok(Target::Replace(p));
        };
        let ft = meta.file_type();
        if ft.is_symlink() {
            let link = fs::read_link(&p)
                .map_err(|e| IoError::io(path.display().to_string(), "read the link", e))?;
            p = match p.parent() {
                Some(parent) if link.is_relative() => parent.join(link),
                _ => link,
            };
            continue;
        }
        if ft.is_dir() {
            return Err(IoError::IsDirectory {
                file: path.display().to_string(),
            });
        }
        if ft.is_file() {
            return Ok(Target::Replace(p));
        }
        return Ok(Target::Through(p));
    }
    Err(IoError::io(
        path.display().to_string(),
        "follow the link",
        std::io::Error::other("too many levels of symbolic links"),
    ))
}

/// Write `path` atomically. `write` gets a buffered writer on a temporary
/// file `.<name>.tmp-<pid>-<n>` in the same directory; when it returns `Ok`
/// the file is flushed, synced and renamed over `path`. On any error (and
/// on [`interrupt`]) the temporary file is removed and `path` is left as it
/// was. Stale temporary files of killed writers of the folder are removed
/// first. `-`, links, FIFOs and devices: see the module doc.
pub fn write_atomic<F>(path: &Path, write: F) -> Result<(), IoError>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let shown = path.display().to_string();
    let target = match target_of(path)? {
        Target::Stdout => {
            let mut out = std::io::stdout().lock();
            write(&mut out)
                .and_then(|()| out.flush())
                .map_err(|e| IoError::io("standard output", "write", e))?;
            return Ok(());
        }
        Target::Through(p) => {
            let file = fs::OpenOptions::new()
                .write(true)
                .open(&p)
                .map_err(|e| IoError::io(shown.clone(), "open for writing", e))?;
            let mut w = BufWriter::with_capacity(1 << 16, file);
            write(&mut w)
                .and_then(|()| w.flush())
                .map_err(|e| IoError::io(shown.clone(), "write", e))?;
            return Ok(());
        }
        Target::Replace(p) => p,
    };
    let Some(name) = target.file_name() else {
        return Err(IoError::Bad {
            file: shown,
            line: 1,
            col: 1,
            column: None,
            message: "the output path has no file name".into(),
            hint: Some("give a path that ends in a file name, e.g. out/tags.csv".into()),
        });
    };
    let dir = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => Path::new(".").to_path_buf(),
    };
    sweep_stale_temps(&dir);
    let tmp = TempPath::new(dir.join(format!(
        ".{}.tmp-{}-{}",
        name.to_string_lossy(),
        std::process::id(),
        next_id()
    )));
    let file = fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(tmp.path())
        .map_err(|e| IoError::io(shown.clone(), "create a temporary file beside it", e))?;
    let mut w = BufWriter::with_capacity(1 << 16, file);
    write(&mut w).map_err(|e| IoError::io(shown.clone(), "write", e))?;
    let file = w
        .into_inner()
        .map_err(|e| IoError::io(shown.clone(), "write", e.into_error()))?;
    file.sync_all()
        .map_err(|e| IoError::io(shown.clone(), "sync", e))?;
    drop(file);
    let _held = publishing();
    fs::rename(tmp.path(), &target).map_err(|e| IoError::io(shown.clone(), "rename", e))?;
    tmp.keep();
    Ok(())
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

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn stale_temp_of_a_dead_writer_is_swept() {
        let dir = tempfile::tempdir().unwrap();
        // pid 0x7fff_fff0 does not run; our own pid does.
        let dead = dir.path().join(".tags.csv.tmp-2147483632-0");
        let live = dir
            .path()
            .join(format!(".tags.csv.tmp-{}-99", std::process::id()));
        fs::write(&dead, "x").unwrap();
        fs::write(&live, "x").unwrap();
        write_atomic(&dir.path().join("tags.csv"), |w| w.write_all(b"new")).unwrap();
        assert!(!dead.exists());
        assert!(live.exists());
        assert_eq!(pid_in(".tmp-12-3", ".tmp-"), Some(12));
        assert_eq!(pid_in(".tmp-12", ".tmp-"), None);
    }

    #[cfg(unix)]
    #[test]
    fn links_are_followed_and_devices_written_through() {
        let dir = tempfile::tempdir().unwrap();
        let real = dir.path().join("real.csv");
        fs::write(&real, "old").unwrap();
        let link = dir.path().join("link.csv");
        std::os::unix::fs::symlink("real.csv", &link).unwrap();
        write_atomic(&link, |w| w.write_all(b"new")).unwrap();
        assert!(
            fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(fs::read(&real).unwrap(), b"new");
        // A device: written in place, never replaced.
        write_atomic(Path::new("/dev/null"), |w| w.write_all(b"x")).unwrap();
        assert!(!Path::new("/dev/null").is_file());
    }

    #[test]
    fn a_failed_create_names_the_users_path() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("missing/tags.csv");
        let e = write_atomic(&p, |w| w.write_all(b"x")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with(&p.display().to_string()), "{msg}");
        assert!(!msg.contains(".tmp-"), "{msg}");
    }
}

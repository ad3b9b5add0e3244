//! Writing files and folders so that a failure never leaves a partial output.
//!
//! A file is written under a fresh temporary name in its own folder (created with
//! `create_new`, so an existing file or a planted symlink of that name is never followed or
//! overwritten), synced, renamed over the destination, and the folder is synced so that the
//! rename survives a crash. A folder (a model bundle, a checkpoint) is built complete under a
//! temporary name and swapped into place with [`replace_dir`].

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Failure of [`atomic_write`]: either the file system or the caller's writer.
#[derive(Debug)]
pub enum AtomicWriteError<E> {
    /// Creating, syncing or renaming the file failed.
    Io(std::io::Error),
    /// The caller's write function failed.
    Inner(E),
}

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A temporary name for `path` in the same folder: `.<name>.<pid>-<n>-<t>.tmp`, distinct for
/// every call in this process (a counter) and unlikely to be guessed by another (the clock).
/// Callers create it with `create_new`, so a name that exists anyway is never reused.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let t = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
    path.with_file_name(format!(".{name}.{}-{n}-{t:08x}.tmp", std::process::id()))
}

/// Creates a fresh temporary file beside `path` (never an existing file or symlink).
fn create_temporary(path: &Path) -> std::io::Result<(PathBuf, File)> {
    let mut last = None;
    for _ in 0..16 {
        let tmp = temporary_path(path);
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => return Ok((tmp, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(last.unwrap_or_else(|| std::io::Error::other("no free temporary name")))
}

/// Syncs the folder holding `path`, so that a rename into it is durable. Folders cannot be
/// opened for syncing on every platform; there the call does nothing.
pub fn sync_parent(path: &Path) -> std::io::Result<()> {
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if cfg!(unix) { File::open(parent)?.sync_all() } else { Ok(()) }
}

/// Writes `path` through `write`, into a fresh temporary file in the same folder that is synced
/// and renamed over `path` only when everything succeeded; then the folder is synced. On failure
/// the temporary file is removed and `path` is untouched.
pub fn atomic_write<E>(path: &Path, write: impl FnOnce(&mut File) -> Result<(), E>) -> Result<(), AtomicWriteError<E>> {
    let (tmp, mut file) = create_temporary(path).map_err(AtomicWriteError::Io)?;
    let result = (|| {
        write(&mut file).map_err(AtomicWriteError::Inner)?;
        file.flush().map_err(AtomicWriteError::Io)?;
        file.sync_all().map_err(AtomicWriteError::Io)?;
        std::fs::rename(&tmp, path).map_err(AtomicWriteError::Io)?;
        sync_parent(path).map_err(AtomicWriteError::Io)
    })();
    drop(file);
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `bytes` to `path` atomically (see [`atomic_write`]).
pub fn atomic_write_bytes(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    atomic_write(path, |f| f.write_all(bytes)).map_err(|e| match e {
        AtomicWriteError::Io(e) | AtomicWriteError::Inner(e) => e,
    })
}

/// A fresh, empty temporary folder beside `path` (for [`replace_dir`]).
pub fn temporary_dir(path: &Path) -> std::io::Result<PathBuf> {
    let mut last = None;
    for _ in 0..16 {
        let tmp = temporary_path(path);
        match std::fs::create_dir(&tmp) {
            Ok(()) => return Ok(tmp),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last = Some(e),
            Err(e) => return Err(e),
        }
    }
    Err(last.unwrap_or_else(|| std::io::Error::other("no free temporary name")))
}

/// Syncs every regular file directly inside `dir` and `dir` itself.
pub fn sync_dir_tree(dir: &Path) -> std::io::Result<()> {
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        if e.file_type()?.is_dir() {
            sync_dir_tree(&e.path())?;
        } else if e.file_type()?.is_file() {
            File::open(e.path())?.sync_all()?;
        }
    }
    if cfg!(unix) { File::open(dir)?.sync_all() } else { Ok(()) }
}

/// Puts the complete folder `tmp` (beside `dest`, same file system) in place of `dest`.
///
/// Its files are synced first. Where `dest` does not exist it is a rename. Where it does, on
/// Linux the two folders are exchanged in one atomic step (`renameat2` with `RENAME_EXCHANGE`),
/// so there is no moment without a complete `dest`, and the old contents are then removed;
/// elsewhere (or on a file system without the exchange) the old folder is renamed aside first
/// and the moment between the two renames is the only window. The parent folder is synced.
pub fn replace_dir(tmp: &Path, dest: &Path) -> std::io::Result<()> {
    sync_dir_tree(tmp)?;
    if std::fs::symlink_metadata(dest).is_err() {
        std::fs::rename(tmp, dest)?;
        return sync_parent(dest);
    }
    if !exchange(tmp, dest)? {
        let aside = temporary_path(dest);
        std::fs::rename(dest, &aside)?;
        if let Err(e) = std::fs::rename(tmp, dest) {
            let _ = std::fs::rename(&aside, dest);
            return Err(e);
        }
        std::fs::rename(&aside, tmp)?;
    }
    sync_parent(dest)?;
    // `tmp` now holds the old contents.
    std::fs::remove_dir_all(tmp)
}

/// Atomically exchanges two paths; `Ok(false)` where the platform or file system cannot.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> std::io::Result<bool> {
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;
    let (ca, cb) = (CString::new(a.as_os_str().as_bytes())?, CString::new(b.as_os_str().as_bytes())?);
    // SAFETY: both are valid NUL-terminated paths that outlive the call; AT_FDCWD resolves them
    // like `rename` does.
    let r = unsafe { libc::renameat2(libc::AT_FDCWD, ca.as_ptr(), libc::AT_FDCWD, cb.as_ptr(), libc::RENAME_EXCHANGE) };
    if r == 0 {
        return Ok(true);
    }
    let e = std::io::Error::last_os_error();
    match e.raw_os_error() {
        Some(libc::EINVAL) | Some(libc::ENOSYS) | Some(libc::ENOTSUP) => Ok(false),
        _ => Err(e),
    }
}

#[cfg(not(target_os = "linux"))]
fn exchange(_: &Path, _: &Path) -> std::io::Result<bool> {
    Ok(false)
}

//! Writing files so that a failure never leaves a partial output.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Failure of [`atomic_write`]: either the file system or the caller's writer.
#[derive(Debug)]
pub enum AtomicWriteError<E> {
    /// Creating, syncing or renaming the file failed.
    Io(std::io::Error),
    /// The caller's write function failed.
    Inner(E),
}

/// The temporary name used while `path` is being written: `.<name>.<pid>.tmp` in the same folder.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

/// Writes `path` through `write`, into a temporary file in the same folder that is renamed over
/// `path` only when everything succeeded. On failure the temporary file is removed and `path`
/// is untouched.
pub fn atomic_write<E>(path: &Path, write: impl FnOnce(&mut File) -> Result<(), E>) -> Result<(), AtomicWriteError<E>> {
    let tmp = temporary_path(path);
    let result = (|| {
        let mut file = File::create(&tmp).map_err(AtomicWriteError::Io)?;
        write(&mut file).map_err(AtomicWriteError::Inner)?;
        file.flush().map_err(AtomicWriteError::Io)?;
        file.sync_all().map_err(AtomicWriteError::Io)?;
        drop(file);
        std::fs::rename(&tmp, path).map_err(AtomicWriteError::Io)
    })();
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

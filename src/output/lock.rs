//! An exclusive lock on an output folder for the whole of a command, so two
//! `talus validate --report DIR` (or `talus report DIR`) never write into one
//! folder at once: the second is refused at once. The lock is the
//! operating system's (flock) on `DIR/.talus.lock`, so it ends with the
//! process however that ends — a killed run leaves no stale lock.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

pub const LOCK_FILE: &str = ".talus.lock";

/// Held while the folder is being written; dropping it unlocks.
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
    pub path: PathBuf,
    /// Whether `acquire` made the folder (then `abandon` removes it).
    created: bool,
}

impl FolderLock {
    /// Creates `dir` if needed and locks it, or says who holds it.
    pub fn acquire(dir: &Path, command: &str) -> Result<FolderLock> {
        let created = !dir.exists();
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        // A lock taken on a file that `abandon` removed meanwhile guards
        // nothing: then try again on the new file.
        for _ in 0..10 {
            let lock = Self::try_acquire(dir, command, created)?;
            if lock.still_linked() {
                return Ok(lock);
            }
        }
        Err(Error::Tool {
            program: format!("talus {command}"),
            message: format!(
                "cannot lock {}: its lock file keeps being replaced",
                dir.display()
            ),
            fix: "wait for the other talus to finish".into(),
        })
    }

    /// Whether the locked file is still the one at the lock's path.
    fn still_linked(&self) -> bool {
        use std::os::unix::fs::MetadataExt;
        match (self._file.metadata(), std::fs::metadata(&self.path)) {
            (Ok(open), Ok(named)) => open.ino() == named.ino() && open.dev() == named.dev(),
            _ => false,
        }
    }

    fn try_acquire(dir: &Path, command: &str, created: bool) -> Result<FolderLock> {
        let path = dir.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                return Err(Error::Tool {
                    program: format!("talus {command}"),
                    message: format!(
                        "{} is being written by another talus ({})",
                        dir.display(),
                        holder.trim()
                    ),
                    fix: "wait for it to finish, or choose another folder".into(),
                });
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(Error::io(&path, e)),
        }
        let who = format!("talus {command}, pid {}", std::process::id());
        let written = file
            .set_len(0)
            .and_then(|()| file.rewind())
            .and_then(|()| file.write_all(who.as_bytes()));
        written.map_err(|e| Error::io(&path, e))?;
        Ok(FolderLock {
            _file: file,
            path,
            created,
        })
    }

    /// For a command that failed before writing anything: removes the lock
    /// file, and the folder if `acquire` made it and it is otherwise empty,
    /// so that bad input leaves no output behind.
    pub fn abandon(self) {
        let _ = std::fs::remove_file(&self.path);
        if self.created {
            if let Some(dir) = self.path.parent() {
                let _ = std::fs::remove_dir(dir); // fails unless empty
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_a_folder_is_refused_until_the_first_is_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let first = FolderLock::acquire(dir.path(), "validate").unwrap();
        let err = FolderLock::acquire(dir.path(), "report")
            .unwrap_err()
            .to_string();
        assert!(err.contains("being written by another talus"), "{err}");
        assert!(
            err.contains(&format!("pid {}", std::process::id())),
            "{err}"
        );
        drop(first);
        FolderLock::acquire(dir.path(), "report").unwrap();
    }
}

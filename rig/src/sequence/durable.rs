//! Writing files so that a crash leaves a usable prefix: append-only files synced at chosen
//! points, and whole-file replacement by rename.
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::formats::FormatError;

/// How hard the writer pushes data to the disk at a commit point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Durability {
    /// `fdatasync` the files (and `fsync` the folder after creating files): what a commit
    /// returns survives a power cut. The default.
    #[default]
    Fsync,
    /// Only hand the bytes to the operating system: survives the process being killed, not the
    /// machine losing power. For tests and benchmarks on throwaway folders.
    Flush,
}

/// An append-only file with a write buffer. `len` counts every byte accepted, `synced_len` what
/// the last [`AppendFile::sync`] made durable.
pub(crate) struct AppendFile {
    path: PathBuf,
    file: BufWriter<File>,
    len: u64,
    synced_len: u64,
    durability: Durability,
}

impl AppendFile {
    /// Creates a new file; fails if it exists (a sequence is never written over).
    pub fn create(path: &Path, durability: Durability, buffer: usize) -> Result<Self, FormatError> {
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(|e| FormatError::io(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            file: BufWriter::with_capacity(buffer, file),
            len: 0,
            synced_len: 0,
            durability,
        })
    }

    pub fn write(&mut self, bytes: &[u8]) -> Result<(), FormatError> {
        self.file
            .write_all(bytes)
            .map_err(|e| FormatError::io(&self.path, e))?;
        self.len += bytes.len() as u64;
        Ok(())
    }

    /// Replaces bytes already written at `offset` (they must lie inside the file) with `bytes`,
    /// without moving the end; durable at the next [`AppendFile::sync`].
    pub fn overwrite_at(&mut self, offset: u64, bytes: &[u8]) -> Result<(), FormatError> {
        use std::os::unix::fs::FileExt;
        debug_assert!(offset + bytes.len() as u64 <= self.len);
        self.file
            .flush()
            .map_err(|e| FormatError::io(&self.path, e))?;
        self.file
            .get_ref()
            .write_all_at(bytes, offset)
            .map_err(|e| FormatError::io(&self.path, e))
    }

    /// Makes everything written so far durable (per [`Durability`]).
    pub fn sync(&mut self) -> Result<(), FormatError> {
        self.file
            .flush()
            .map_err(|e| FormatError::io(&self.path, e))?;
        if self.durability == Durability::Fsync {
            self.file
                .get_ref()
                .sync_data()
                .map_err(|e| FormatError::io(&self.path, e))?;
        }
        self.synced_len = self.len;
        Ok(())
    }

    pub fn len(&self) -> u64 {
        self.len
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Writes `bytes` to `path` whole or not at all: a temporary file, synced, renamed over `path`,
/// then the folder synced. A reader sees the old content or the new, never a mix.
pub fn write_atomic(path: &Path, bytes: &[u8], durability: Durability) -> Result<(), FormatError> {
    let mut tmp_name = path.file_name().unwrap_or_default().to_os_string();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    {
        let mut f = File::create(&tmp).map_err(|e| FormatError::io(&tmp, e))?;
        f.write_all(bytes).map_err(|e| FormatError::io(&tmp, e))?;
        if durability == Durability::Fsync {
            f.sync_all().map_err(|e| FormatError::io(&tmp, e))?;
        }
    }
    std::fs::rename(&tmp, path).map_err(|e| FormatError::io(path, e))?;
    if let Some(dir) = path.parent() {
        sync_dir(dir, durability)?;
    }
    Ok(())
}

/// Makes the names of files created in `dir` durable (POSIX needs an fsync of the folder).
pub(crate) fn sync_dir(dir: &Path, durability: Durability) -> Result<(), FormatError> {
    if durability == Durability::Flush || cfg!(not(unix)) {
        return Ok(());
    }
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|e| FormatError::io(dir, e))
}

/// Writes a whole new file and makes it durable (frame files: written once, never appended).
pub fn write_new_file(
    path: &Path,
    bytes: &[u8],
    durability: Durability,
) -> Result<(), FormatError> {
    let mut f = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
        .map_err(|e| FormatError::io(path, e))?;
    f.write_all(bytes).map_err(|e| FormatError::io(path, e))?;
    if durability == Durability::Fsync {
        f.sync_data().map_err(|e| FormatError::io(path, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn append_and_atomic_replace() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        let mut f = AppendFile::create(&p, Durability::Fsync, 4).unwrap();
        f.write(b"hello ").unwrap();
        f.write(b"world").unwrap();
        assert_eq!((f.len(), f.synced_len), (11, 0));
        f.sync().unwrap();
        assert_eq!(f.synced_len, 11);
        assert_eq!(std::fs::read(&p).unwrap(), b"hello world");
        assert!(
            AppendFile::create(&p, Durability::Flush, 4).is_err(),
            "never overwrites"
        );
        write_atomic(&p, b"new", Durability::Fsync).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
        assert!(!dir.path().join("a.txt.tmp").exists());
    }
}

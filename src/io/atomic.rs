//! Atomic file output: a reader never sees a half-written file.
//!
//! Every output file (CSV histories, VTK snapshots, `.pvd` collections, PNG plots) is first
//! written to a hidden temporary file in the same directory (`.<file>.tmp-<pid>`), flushed,
//! fsynced, and then renamed over the target. A rename within one directory is atomic on POSIX
//! file systems, so after a crash, a full disk or a kill the target is either the old complete
//! file or the new complete file, never a truncated mix. The directory is fsynced after the
//! rename (best effort) so the new name itself survives a power loss.
//!
//! ```no_run
//! use std::io::Write;
//! use sandrubber::io::atomic::{write_atomic, AtomicFile};
//! # fn main() -> Result<(), sandrubber::io::atomic::IoError> {
//! write_atomic("runs/x/summary.txt".as_ref(), b"done\n")?;
//!
//! let mut f = AtomicFile::create("runs/x/history.csv".as_ref())?;
//! writeln!(f, "t,force").map_err(|e| f.write_error(e))?;
//! f.commit()?; // without commit, dropping `f` removes the temporary file
//! # Ok(()) }
//! ```

use std::collections::HashSet;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

/// Failure to write an output file. Every message names the target path and the OS error,
/// e.g. `cannot write 'runs/x/history.csv': No space left on device`.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The temporary file next to the target could not be created (missing directory,
    /// permissions, read-only file system, ...).
    #[error("cannot create '{}': {}", path.display(), os_message(source))]
    Create {
        /// The target path that was to be written.
        path: PathBuf,
        /// The underlying OS error.
        source: io::Error,
    },
    /// Writing, flushing or fsyncing the data failed (full disk, I/O error, ...).
    #[error("cannot write '{}': {}", path.display(), os_message(source))]
    Write {
        /// The target path that was to be written.
        path: PathBuf,
        /// The underlying OS error.
        source: io::Error,
    },
    /// Renaming the complete temporary file over the target failed.
    #[error("cannot replace '{}': {}", path.display(), os_message(source))]
    Rename {
        /// The target path that was to be written.
        path: PathBuf,
        /// The underlying OS error.
        source: io::Error,
    },
    /// The target path has no file-name component (e.g. `""`, `/` or `runs/..`).
    #[error("cannot write '{}': not a file path", path.display())]
    NotAFile {
        /// The offending path.
        path: PathBuf,
    },
}

impl IoError {
    /// The target path the failed write was for.
    pub fn path(&self) -> &Path {
        match self {
            IoError::Create { path, .. }
            | IoError::Write { path, .. }
            | IoError::Rename { path, .. }
            | IoError::NotAFile { path } => path,
        }
    }

    /// The kind of the underlying OS error (`InvalidInput` for [`IoError::NotAFile`]).
    pub fn kind(&self) -> io::ErrorKind {
        match self {
            IoError::Create { source, .. }
            | IoError::Write { source, .. }
            | IoError::Rename { source, .. } => source.kind(),
            IoError::NotAFile { .. } => io::ErrorKind::InvalidInput,
        }
    }
}

/// The OS error text without Rust's " (os error N)" suffix: "No space left on device".
fn os_message(e: &io::Error) -> String {
    let s = e.to_string();
    if let Some(code) = e.raw_os_error() {
        let suffix = format!(" (os error {code})");
        if let Some(stripped) = s.strip_suffix(&suffix) {
            return stripped.to_string();
        }
    }
    s
}

/// Writes `bytes` to `path` atomically: temporary file `.<file>.tmp-<pid>` in the same
/// directory, fsync, rename over `path`. On error the target is left untouched and the
/// temporary file is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes).map_err(|e| f.write_error(e))?;
    f.commit()
}

/// Temporary paths currently open in this process, so two writers of the same target in one
/// process (other processes have other pids) never share a temporary file.
fn temps_in_use() -> &'static Mutex<HashSet<PathBuf>> {
    static IN_USE: OnceLock<Mutex<HashSet<PathBuf>>> = OnceLock::new();
    IN_USE.get_or_init(|| Mutex::new(HashSet::new()))
}

/// Reserves a temporary path for `target` (`.<file>.tmp-<pid>`, or `.<file>.tmp-<pid>-<n>`
/// when this process already writes the same target).
fn reserve_temp(target: &Path) -> Result<PathBuf, IoError> {
    let name = target.file_name().ok_or_else(|| IoError::NotAFile {
        path: target.to_path_buf(),
    })?;
    let dir = target.parent().unwrap_or_else(|| Path::new(""));
    let pid = std::process::id();
    let mut in_use = temps_in_use()
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    let mut n = 0u64;
    loop {
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".tmp-{pid}"));
        if n > 0 {
            tmp_name.push(format!("-{n}"));
        }
        let tmp = dir.join(tmp_name);
        if in_use.insert(tmp.clone()) {
            return Ok(tmp);
        }
        n += 1;
    }
}

/// Removes the temporary files that killed writers left in `dir` (`.<file>.tmp-<pid>[-<n>]`;
/// a killed process never reaches its rename or its cleanup). Call before resuming a run in a
/// folder whose previous process was killed. Returns how many were removed.
pub fn remove_stale_temps(dir: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for e in entries.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        let Some(rest) = name.strip_prefix('.') else {
            continue;
        };
        let Some((_, tail)) = rest.rsplit_once(".tmp-") else {
            continue;
        };
        let is_temp = !tail.is_empty() && tail.chars().all(|c| c.is_ascii_digit() || c == '-');
        if is_temp && e.path().is_file() && std::fs::remove_file(e.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

fn release_temp(tmp: &Path) {
    temps_in_use()
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
        .remove(tmp);
}

/// A buffered output file that appears at its target path only when [`AtomicFile::commit`]
/// succeeds. Dropping it without commit (an early `?` return, a panic) removes the temporary
/// file and leaves any previous target untouched.
///
/// `Write` errors are plain [`std::io::Error`]s; wrap them with [`AtomicFile::write_error`] to
/// get an [`IoError`] naming the target.
#[derive(Debug)]
pub struct AtomicFile {
    target: PathBuf,
    tmp: PathBuf,
    writer: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Creates the temporary file next to `path` (the directory must exist). A stale temporary
    /// file of a dead process with the same pid is overwritten.
    pub fn create(path: &Path) -> Result<Self, IoError> {
        let tmp = reserve_temp(path)?;
        let file = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp);
        match file {
            Ok(file) => Ok(AtomicFile {
                target: path.to_path_buf(),
                tmp,
                writer: Some(BufWriter::with_capacity(1 << 16, file)),
            }),
            Err(source) => {
                release_temp(&tmp);
                Err(IoError::Create {
                    path: path.to_path_buf(),
                    source,
                })
            }
        }
    }

    /// The target path this file will be renamed to.
    pub fn path(&self) -> &Path {
        &self.target
    }

    /// The temporary path being written.
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// Wraps an error from this file's `Write` methods into an [`IoError::Write`] naming the
    /// target path.
    pub fn write_error(&self, source: io::Error) -> IoError {
        IoError::Write {
            path: self.target.clone(),
            source,
        }
    }

    /// Flushes, fsyncs and renames the temporary file over the target, then fsyncs the
    /// directory (best effort: some file systems refuse a directory fsync). On error the
    /// temporary file is removed and the target is untouched.
    pub fn commit(mut self) -> Result<(), IoError> {
        let Some(writer) = self.writer.take() else {
            // Unreachable in practice: the writer is only taken here or in drop.
            return Err(self.write_error(io::Error::other("file already closed")));
        };
        let file = writer
            .into_inner()
            .map_err(|e| self.write_error(e.into_error()))?;
        file.sync_all().map_err(|e| self.write_error(e))?;
        drop(file);
        std::fs::rename(&self.tmp, &self.target).map_err(|source| IoError::Rename {
            path: self.target.clone(),
            source,
        })?;
        // The temporary name no longer exists: nothing left for drop to remove.
        release_temp(&self.tmp);
        self.tmp = PathBuf::new();
        sync_dir(&self.target);
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self.writer.as_mut() {
            Some(w) => w.write(buf),
            None => Err(io::Error::other("file already closed")),
        }
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        match self.writer.as_mut() {
            Some(w) => w.write_all(buf),
            None => Err(io::Error::other("file already closed")),
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        match self.writer.as_mut() {
            Some(w) => w.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if let Some(writer) = self.writer.take() {
            // Discard the buffer instead of flushing it into a file that is removed anyway.
            let (file, _unwritten) = writer.into_parts();
            drop(file);
        }
        if !self.tmp.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.tmp);
            release_temp(&self.tmp);
        }
    }
}

/// Fsyncs the directory holding `path` so a completed rename survives a power loss. Errors are
/// ignored: the data itself is already synced and some file systems reject directory fsync.
fn sync_dir(path: &Path) {
    #[cfg(unix)]
    {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
    #[cfg(not(unix))]
    let _ = path;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh empty directory under the system temp dir, removed on drop.
    struct TestDir(PathBuf);

    impl TestDir {
        fn new(tag: &str) -> Self {
            use std::sync::atomic::{AtomicU32, Ordering};
            static N: AtomicU32 = AtomicU32::new(0);
            let n = N.fetch_add(1, Ordering::Relaxed);
            let dir = std::env::temp_dir().join(format!(
                "sandrubber-atomic-{}-{}-{tag}",
                std::process::id(),
                n
            ));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).unwrap();
            TestDir(dir)
        }

        fn entries(&self) -> Vec<String> {
            let mut v: Vec<String> = std::fs::read_dir(&self.0)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        }
    }

    impl Drop for TestDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    #[test]
    fn write_atomic_creates_and_replaces() {
        let d = TestDir::new("replace");
        let p = d.0.join("history.csv");
        write_atomic(&p, b"first\n").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"first\n");
        write_atomic(&p, b"second\n").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second\n");
        assert_eq!(d.entries(), vec!["history.csv".to_string()]);
    }

    #[test]
    fn commit_leaves_no_temp_file() {
        let d = TestDir::new("commit");
        let p = d.0.join("out.csv");
        let mut f = AtomicFile::create(&p).unwrap();
        let tmp = f.temp_path().to_path_buf();
        assert_eq!(
            tmp.file_name().unwrap().to_string_lossy(),
            format!(".out.csv.tmp-{}", std::process::id())
        );
        for i in 0..10_000 {
            writeln!(f, "{i},{}", i * 2).unwrap();
        }
        assert!(!p.exists(), "target must not appear before commit");
        f.commit().unwrap();
        assert!(!tmp.exists());
        assert_eq!(d.entries(), vec!["out.csv".to_string()]);
        let text = std::fs::read_to_string(&p).unwrap();
        assert_eq!(text.lines().count(), 10_000);
        assert_eq!(text.lines().last(), Some("9999,19998"));
    }

    #[test]
    fn drop_without_commit_leaves_no_target_and_no_temp() {
        let d = TestDir::new("drop");
        let p = d.0.join("out.vtu");
        {
            let mut f = AtomicFile::create(&p).unwrap();
            f.write_all(&[b'x'; 100_000]).unwrap();
            assert!(f.temp_path().exists());
        }
        assert!(!p.exists());
        assert!(d.entries().is_empty(), "left: {:?}", d.entries());
    }

    #[test]
    fn drop_without_commit_keeps_previous_target() {
        let d = TestDir::new("keep");
        let p = d.0.join("series.pvd");
        write_atomic(&p, b"old complete file").unwrap();
        {
            let mut f = AtomicFile::create(&p).unwrap();
            f.write_all(b"new, half-written").unwrap();
        }
        assert_eq!(std::fs::read(&p).unwrap(), b"old complete file");
        assert_eq!(d.entries(), vec!["series.pvd".to_string()]);
    }

    #[test]
    fn two_writers_of_one_target_use_distinct_temp_files() {
        let d = TestDir::new("two");
        let p = d.0.join("a.csv");
        let mut a = AtomicFile::create(&p).unwrap();
        let mut b = AtomicFile::create(&p).unwrap();
        assert_ne!(a.temp_path(), b.temp_path());
        a.write_all(b"from a").unwrap();
        b.write_all(b"from b").unwrap();
        a.commit().unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"from a");
        b.commit().unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"from b");
        assert_eq!(d.entries(), vec!["a.csv".to_string()]);
    }

    #[test]
    fn missing_directory_error_names_path_and_os_error() {
        let d = TestDir::new("missing");
        let p = d.0.join("no/such/dir/x.csv");
        let err = write_atomic(&p, b"x").unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::NotFound);
        assert_eq!(
            err.to_string(),
            format!("cannot create '{}': No such file or directory", p.display())
        );
        assert!(d.entries().is_empty());
    }

    #[test]
    fn not_a_file_path_is_an_error() {
        let err = write_atomic(Path::new("/"), b"x").unwrap_err();
        assert!(matches!(err, IoError::NotAFile { .. }), "{err}");
        let err = AtomicFile::create(Path::new("")).unwrap_err();
        assert_eq!(err.kind(), io::ErrorKind::InvalidInput);
    }

    #[test]
    fn message_format_matches_the_documented_one() {
        let err = IoError::Write {
            path: PathBuf::from("runs/x/history.csv"),
            source: io::Error::from_raw_os_error(28), // ENOSPC on Linux
        };
        #[cfg(target_os = "linux")]
        assert_eq!(
            err.to_string(),
            "cannot write 'runs/x/history.csv': No space left on device"
        );
        assert_eq!(err.path(), Path::new("runs/x/history.csv"));
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn full_device_reports_no_space() {
        // /dev/full accepts opens and fails every write with ENOSPC. The temporary file cannot
        // live in /dev, so exercise the error path of the writer directly.
        let Ok(file) = OpenOptions::new().write(true).open("/dev/full") else {
            return;
        };
        let mut f = AtomicFile {
            target: PathBuf::from("runs/x/history.csv"),
            tmp: PathBuf::new(),
            writer: Some(BufWriter::new(file)),
        };
        f.write_all(b"t,force\n").unwrap(); // buffered
        let err = f.commit().unwrap_err();
        assert_eq!(
            err.to_string(),
            "cannot write 'runs/x/history.csv': No space left on device"
        );
    }
}

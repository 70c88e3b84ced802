//! All-or-nothing outputs. A command stages every file it writes (model, trace, predictions) and
//! puts them in place only once all of them are written and synced: a failure leaves every
//! target as it was, and a `kill -9` leaves nothing behind, or something the next run removes.
//!
//! A staged file never has a name a reader could guess before it exists. On Linux it is an
//! unnamed `O_TMPFILE` in the target's folder, given a random name (`linkat`) only when it is
//! complete and synced, and renamed over the target at once. Elsewhere, or on a file system
//! without `O_TMPFILE`, it is created exclusively under a random name (the `tempfile` crate);
//! such a file left by a killed run is removed by the next write to the same target. Neither
//! opens through a symlink: a planted link at the target is replaced, not written through.
//! Every folder is synced after its renames, so the new names survive a power cut.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

use crate::error::TrainError;

/// The suffix of every named temporary file.
const SUFFIX: &str = ".mlcur-tmp";

/// How old a named temporary file must be before a later write removes it: far longer than any
/// write takes, so a concurrent writer's file is never taken.
const STALE_AFTER: Duration = Duration::from_secs(600);

/// One staged file: complete, synced, and with a random name in its target's folder.
#[derive(Debug)]
struct Staged {
    target: PathBuf,
    temp: tempfile::TempPath,
}

/// Files written together: [`Outputs::stage`] each, then [`Outputs::commit`]. Dropping it
/// without a commit removes every staged file and touches no target.
#[derive(Debug, Default)]
pub struct Outputs {
    staged: Vec<Staged>,
}

/// The folder and file name of `path`, checking that the folder exists and `path` is not a
/// folder itself. Commands call it before their work, so a wrong path fails at once.
///
/// # Errors
///
/// [`TrainError::Io`] when the path has no file name, or its folder does not exist or is not a
/// folder.
pub fn check_target(path: &Path) -> Result<(PathBuf, std::ffi::OsString), TrainError> {
    let bad = |m: &str| TrainError::Io {
        path: path.into(),
        source: std::io::Error::new(std::io::ErrorKind::InvalidInput, m.to_owned()),
    };
    let name = path.file_name().ok_or_else(|| bad("the path has no file name"))?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(bad("its folder does not exist"));
    }
    if path.is_dir() {
        return Err(bad("it is a folder"));
    }
    Ok((dir, name.to_owned()))
}

/// Whether two paths name the same file, existing or not (same folder and name).
pub fn same_target(a: &Path, b: &Path) -> bool {
    let key = |p: &Path| {
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        (
            std::fs::canonicalize(dir).unwrap_or_else(|_| dir.into()),
            p.file_name().map(std::ffi::OsStr::to_os_string),
        )
    };
    key(a) == key(b)
}

impl Outputs {
    /// No files yet.
    pub fn new() -> Self {
        Outputs::default()
    }

    /// Writes `bytes` for `path` into a temporary file in its folder and syncs it. A path that
    /// names the same file as one staged before is refused.
    ///
    /// # Errors
    ///
    /// [`TrainError::Io`] when the temporary file beside `path` cannot be created or written.
    pub fn stage(&mut self, path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
        if let Some(s) = self.staged.iter().find(|s| same_target(&s.target, path)) {
            return Err(TrainError::Io {
                path: path.into(),
                source: std::io::Error::new(
                    std::io::ErrorKind::AlreadyExists,
                    format!("{} is written twice by one command", s.target.display()),
                ),
            });
        }
        let (dir, name) = check_target(path)?;
        let io = |source| TrainError::Io { path: path.into(), source };
        let prefix = format!(".{}.", name.to_string_lossy());
        remove_stale(&dir, &prefix);
        let temp = write_unnamed(&dir, &prefix, bytes)
            .or_else(|_| write_named(&dir, &prefix, bytes))
            .map_err(io)?;
        self.staged.push(Staged { target: path.into(), temp });
        Ok(())
    }

    /// Renames every staged file over its target, then syncs each folder.
    ///
    /// # Errors
    ///
    /// [`TrainError::Io`] when a staged file cannot be moved into place; the files moved before
    /// stay, none is half-written.
    pub fn commit(self) -> Result<(), TrainError> {
        let mut dirs: Vec<PathBuf> = Vec::new();
        for s in self.staged {
            let dir = s.temp.parent().map(Path::to_path_buf).unwrap_or_else(|| ".".into());
            s.temp
                .persist(&s.target)
                .map_err(|e| TrainError::Io { path: s.target.clone(), source: e.error })?;
            if !dirs.contains(&dir) {
                dirs.push(dir);
            }
        }
        for dir in dirs {
            // Opening a folder to sync it works on Unix; elsewhere the rename is what there is.
            if let Ok(d) = File::open(&dir) {
                d.sync_all()
                    .or_else(ignore_unsupported)
                    .map_err(|source| TrainError::Io { path: dir.clone(), source })?;
            }
        }
        Ok(())
    }
}

/// Some file systems cannot sync a folder; that is not a failed write.
fn ignore_unsupported(e: std::io::Error) -> std::io::Result<()> {
    match e.kind() {
        std::io::ErrorKind::Unsupported | std::io::ErrorKind::InvalidInput => Ok(()),
        _ => Err(e),
    }
}

/// An `O_TMPFILE` in `dir`, written and synced, then linked under a random name.
#[cfg(target_os = "linux")]
fn write_unnamed(dir: &Path, prefix: &str, bytes: &[u8]) -> std::io::Result<tempfile::TempPath> {
    use rustix::fs::{AtFlags, CWD, Mode, OFlags};
    let fd = rustix::fs::openat(
        CWD,
        dir,
        OFlags::TMPFILE | OFlags::WRONLY | OFlags::CLOEXEC,
        Mode::from_raw_mode(0o666),
    )?;
    let mut file = File::from(fd);
    file.write_all(bytes)?;
    file.sync_all()?;
    let proc_path = format!("/proc/self/fd/{}", std::os::fd::AsRawFd::as_raw_fd(&file));
    let linked = tempfile::Builder::new().prefix(prefix).suffix(SUFFIX).make_in(dir, |p| {
        rustix::fs::linkat(CWD, proc_path.as_str(), CWD, p, AtFlags::SYMLINK_FOLLOW)
            .map_err(std::io::Error::from)
    })?;
    Ok(linked.into_temp_path())
}

#[cfg(not(target_os = "linux"))]
fn write_unnamed(_: &Path, _: &str, _: &[u8]) -> std::io::Result<tempfile::TempPath> {
    Err(std::io::ErrorKind::Unsupported.into())
}

/// A file created exclusively under a random name in `dir`, written and synced.
fn write_named(dir: &Path, prefix: &str, bytes: &[u8]) -> std::io::Result<tempfile::TempPath> {
    let mut b = tempfile::Builder::new();
    b.prefix(prefix).suffix(SUFFIX);
    #[cfg(unix)]
    b.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o644));
    let mut file = b.tempfile_in(dir)?;
    file.write_all(bytes)?;
    file.as_file().sync_all()?;
    Ok(file.into_temp_path())
}

/// Removes this target's named temporary files that a killed run left (older than
/// [`STALE_AFTER`]). Best effort: a file it cannot remove stays.
fn remove_stale(dir: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let now = SystemTime::now();
    for e in entries.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        if !(name.starts_with(prefix) && name.ends_with(SUFFIX)) {
            continue;
        }
        let old = e
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| now.duration_since(t).ok())
            .is_some_and(|age| age > STALE_AFTER);
        if old {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Writes one file all-or-nothing: [`Outputs::stage`] then [`Outputs::commit`]. Readers see the
/// old file or the new one, never a partial one.
///
/// # Errors
///
/// [`TrainError::Io`] when the temporary file cannot be written or renamed over `path`; `path` is
/// then unchanged.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
    let mut out = Outputs::new();
    out.stage(path, bytes)?;
    out.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("mlcur-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn listing(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_dropped_stage_touches_nothing_and_leaves_nothing() {
        let d = folder("drop");
        std::fs::write(d.join("a"), b"old").unwrap();
        let mut out = Outputs::new();
        out.stage(&d.join("a"), b"new").unwrap();
        out.stage(&d.join("b"), b"new").unwrap();
        drop(out);
        assert_eq!(std::fs::read(d.join("a")).unwrap(), b"old");
        assert_eq!(listing(&d), ["a"]);
    }

    #[test]
    fn a_commit_writes_every_file_and_nothing_else() {
        let d = folder("commit");
        let mut out = Outputs::new();
        out.stage(&d.join("a"), b"1").unwrap();
        out.stage(&d.join("b"), b"2").unwrap();
        out.commit().unwrap();
        assert_eq!(listing(&d), ["a", "b"]);
        assert_eq!(std::fs::read(d.join("b")).unwrap(), b"2");
    }

    #[test]
    fn the_same_target_twice_and_a_missing_folder_are_refused() {
        let d = folder("twice");
        let mut out = Outputs::new();
        out.stage(&d.join("a"), b"1").unwrap();
        let e = out.stage(&d.join(".").join("a"), b"2").unwrap_err();
        assert!(format!("{e:#}").contains("cannot read or write"), "{e}");
        assert!(check_target(&d.join("nope").join("a")).is_err());
        assert!(check_target(&d).is_err());
    }

    #[cfg(unix)]
    #[test]
    fn a_planted_symlink_is_replaced_not_written_through() {
        let d = folder("symlink");
        std::fs::write(d.join("victim"), b"keep").unwrap();
        std::os::unix::fs::symlink(d.join("victim"), d.join("model")).unwrap();
        write_atomically(&d.join("model"), b"model").unwrap();
        assert_eq!(std::fs::read(d.join("victim")).unwrap(), b"keep");
        assert_eq!(std::fs::read(d.join("model")).unwrap(), b"model");
        assert!(!std::fs::symlink_metadata(d.join("model")).unwrap().file_type().is_symlink());
    }

    #[test]
    fn a_stale_named_temporary_is_removed_by_the_next_write() {
        let d = folder("stale");
        let stale = d.join(format!(".m.abc123{SUFFIX}"));
        let fresh = d.join(format!(".m.def456{SUFFIX}"));
        std::fs::write(&stale, b"partial").unwrap();
        std::fs::write(&fresh, b"someone else's, in progress").unwrap();
        let old = SystemTime::now() - 2 * STALE_AFTER;
        File::options().write(true).open(&stale).unwrap().set_modified(old).unwrap();
        write_atomically(&d.join("m"), b"model").unwrap();
        assert_eq!(listing(&d), [format!(".m.def456{SUFFIX}"), "m".into()]);
    }
}

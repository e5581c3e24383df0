//! The files the commands write (`simulate`, `replay`, `calibrate`), all through one
//! policy:
//!
//! - A target is a regular file (replaced), a directory (for a directory output), or
//!   missing (created). Device files, FIFOs and sockets are refused: writing a bag into
//!   `/dev/full` or a FIFO is a mistake, and replacing the device node by a file (what a
//!   rename onto it would do, as root) is worse. A symlink is resolved and its target
//!   judged the same way; a regular target is replaced and the link kept. A dangling
//!   symlink is refused rather than guessed through.
//! - Nothing is written to a target until the whole run has succeeded: every file goes
//!   to a temporary name in the target's own directory (so the rename stays on one file
//!   system), a new directory is built under a temporary name, and [`Staged::commit`]
//!   renames them into place. A failed run drops the [`Staged`] set, which removes every
//!   temporary, so no partial or truncated output is left behind.

use std::ffi::OsString;
use std::fs::FileType;
use std::io;
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Why an output was not written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The target may not be written (a device, an input of the run, a dangling link, …).
    #[error("{path}: {reason}")]
    Refused {
        /// The target.
        path: String,
        /// Why it is refused.
        reason: String,
    },
    /// A file-system operation failed.
    #[error("{action} {path}: {source}")]
    Io {
        /// What was being done (`creating`, `writing`, `renaming to`, …).
        action: &'static str,
        /// The file or directory it was done to.
        path: String,
        /// The operating system's error.
        source: io::Error,
    },
}

fn refused(path: &Path, reason: impl Into<String>) -> OutputError {
    OutputError::Refused {
        path: path.display().to_string(),
        reason: reason.into(),
    }
}

fn io_error<'a>(
    action: &'static str,
    path: &'a Path,
) -> impl FnOnce(io::Error) -> OutputError + 'a {
    move |source| OutputError::Io {
        action,
        path: path.display().to_string(),
        source,
    }
}

/// What a non-regular, non-directory entry is, for the error.
fn kind(t: &FileType) -> &'static str {
    if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// What exists at a target, symlinks resolved.
enum Existing {
    Missing,
    File(PathBuf),
    Dir(PathBuf),
}

fn existing(path: &Path) -> Result<Existing, OutputError> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Existing::Missing),
        Err(e) => return Err(io_error("inspecting", path)(e)),
    };
    let (real, t) = if meta.file_type().is_symlink() {
        let real = std::fs::canonicalize(path).map_err(|e| {
            refused(
                path,
                format!("is a symlink whose target cannot be resolved ({e}); name the file itself"),
            )
        })?;
        let t = std::fs::metadata(&real)
            .map_err(io_error("inspecting", &real))?
            .file_type();
        (real, t)
    } else {
        (path.to_owned(), meta.file_type())
    };
    let through = |what: &str| {
        if real == path {
            format!("is {what}")
        } else {
            format!("is a symlink to {}, {what}", real.display())
        }
    };
    if t.is_file() {
        Ok(Existing::File(real))
    } else if t.is_dir() {
        Ok(Existing::Dir(real))
    } else {
        Err(refused(
            path,
            format!(
                "{}; only regular files and directories are written",
                through(kind(&t))
            ),
        ))
    }
}

/// Refuses `path` as a file output unless it is missing or a regular file (through a
/// symlink), before any work is done for it.
pub fn check_file(path: &Path) -> Result<(), OutputError> {
    file_target(path).map(|_| ())
}

/// The path a file output `path` is renamed onto: itself, or a symlink's target.
fn file_target(path: &Path) -> Result<PathBuf, OutputError> {
    match existing(path)? {
        Existing::Missing => Ok(path.to_owned()),
        Existing::File(real) => Ok(real),
        Existing::Dir(_) => Err(refused(path, "is a directory, not a file")),
    }
}

/// Where `path` leads: symlinks resolved as far as it exists, the missing rest (an
/// output not written yet, its new parents) appended as written.
fn resolved(path: &Path) -> PathBuf {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_owned());
    let mut head = absolute.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(real) = std::fs::canonicalize(head) {
            return rest.iter().rev().fold(real, |p, name| p.join(name));
        }
        match (head.parent(), head.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_owned());
                head = parent;
            }
            _ => return absolute,
        }
    }
}

/// Whether `a` and `b` are one existing file or directory (through symlinks and hard
/// links alike).
fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(a), Ok(b)) => (a.dev(), a.ino()) == (b.dev(), b.ino()),
        _ => false,
    }
}

/// The refusal of an output that would change an input.
fn overwrites(
    output: &str,
    relation: &str,
    input_role: &str,
    input: &Path,
    via: &str,
) -> OutputError {
    OutputError::Refused {
        path: output.to_owned(),
        reason: format!(
            "{relation} {input_role} {}{via}; a command never writes over what it reads, so \
             nothing was written",
            input.display()
        ),
    }
}

/// Refuses the output `path` (named on the command line by `role`, such as `--out`) if
/// writing it could change an input: it is one of `inputs` (role, path) once symlinks
/// and hard links are seen through, or it lies inside an input that is a directory (a
/// rosbag2 bag). Called before anything is written, so a refused run writes nothing.
pub fn refuse_inputs(role: &str, path: &Path, inputs: &[(&str, &Path)]) -> Result<(), OutputError> {
    let target = resolved(path);
    for (input_role, input) in inputs {
        let real = resolved(input);
        let plain = real == *input && target == path;
        let (relation, via) = if same_file(path, input) || target == real {
            let via = if target != real {
                " (one file under two names)".to_owned()
            } else if plain {
                String::new()
            } else {
                format!(" (both are {})", real.display())
            };
            let dir = std::fs::metadata(input).is_ok_and(|m| m.is_dir());
            (if dir { "is" } else { "would write over" }, via)
        } else if std::fs::metadata(input).is_ok_and(|m| m.is_dir()) && target.starts_with(&real) {
            let via = if plain {
                String::new()
            } else {
                format!(" ({} is in {})", target.display(), real.display())
            };
            ("lies inside the directory", via)
        } else {
            continue;
        };
        return Err(overwrites(
            &format!("{role} {}", path.display()),
            relation,
            input_role,
            input,
            &via,
        ));
    }
    Ok(())
}

/// Refuses to run with stdout writing into one of `inputs`: `leg_dh params --config
/// c.yaml >> c.yaml` would append to the file being read (and with `>` the shell has
/// emptied it before the command starts, so it would read as no file at all).
pub fn refuse_stdout_onto(inputs: &[(&str, &Path)]) -> Result<(), OutputError> {
    use std::os::fd::AsFd;
    let Ok(fd) = io::stdout().as_fd().try_clone_to_owned() else {
        return Ok(());
    };
    let Ok(out) = std::fs::File::from(fd).metadata() else {
        return Ok(());
    };
    if !out.is_file() {
        return Ok(());
    }
    for (input_role, input) in inputs {
        if std::fs::metadata(input).is_ok_and(|m| (m.dev(), m.ino()) == (out.dev(), out.ino())) {
            return Err(overwrites(
                "stdout (redirected)",
                "is",
                input_role,
                input,
                " (redirected with `>`, the shell emptied it before the command started)",
            ));
        }
    }
    Ok(())
}

/// A name beside `path` for its temporary: hidden, unique to this process and call.
fn temp_beside(path: &Path) -> Result<PathBuf, OutputError> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .ok_or_else(|| refused(path, "names no file"))?;
    let mut tmp = OsString::from(".");
    tmp.push(name);
    tmp.push(format!(
        ".{}.{}.tmp",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    Ok(parent(path).join(tmp))
}

fn parent(path: &Path) -> &Path {
    path.parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
}

/// A set of outputs written under temporary names, put in place together by
/// [`Staged::commit`] or removed when dropped uncommitted.
#[derive(Debug, Default)]
pub struct Staged {
    /// (temporary, target) files, renamed first.
    files: Vec<(PathBuf, PathBuf)>,
    /// (temporary, target) new directories, renamed after their files.
    dirs: Vec<(PathBuf, PathBuf)>,
    /// Scratch directories removed whatever happens.
    scratch: Vec<PathBuf>,
}

impl Staged {
    /// An empty set: nothing staged yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The directory to write the outputs of `path` into: `path` itself (symlinks
    /// resolved) when it is a directory already, or a new one under a temporary name
    /// that becomes `path` on commit. Missing parents are created.
    pub fn dir(&mut self, path: &Path) -> Result<PathBuf, OutputError> {
        match existing(path)? {
            Existing::Dir(real) => Ok(real),
            Existing::File(_) => Err(refused(path, "is a file, not a directory")),
            Existing::Missing => {
                let parent = parent(path);
                std::fs::create_dir_all(parent).map_err(io_error("creating", parent))?;
                let tmp = temp_beside(path)?;
                std::fs::create_dir(&tmp).map_err(io_error("creating", &tmp))?;
                self.dirs.push((tmp.clone(), path.to_owned()));
                Ok(tmp)
            }
        }
    }

    /// A temporary path to write the output `path` to (an empty file is created there,
    /// so the name is ours), renamed onto `path` (or a symlink's target) on commit.
    pub fn file(&mut self, path: &Path) -> Result<PathBuf, OutputError> {
        let target = file_target(path)?;
        let tmp = temp_beside(&target)?;
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(io_error("creating", &tmp))?;
        self.files.push((tmp.clone(), target));
        Ok(tmp)
    }

    /// `bytes` as the output `path`.
    pub fn write(&mut self, path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
        let tmp = self.file(path)?;
        std::fs::write(&tmp, bytes).map_err(io_error("writing", &tmp))
    }

    /// A scratch directory beside `path`, removed when the set is committed or dropped
    /// (for writers that must name their own files, such as the simulator's bag).
    pub fn scratch_dir(&mut self, path: &Path) -> Result<PathBuf, OutputError> {
        let tmp = temp_beside(path)?;
        std::fs::create_dir(&tmp).map_err(io_error("creating", &tmp))?;
        self.scratch.push(tmp.clone());
        Ok(tmp)
    }

    /// Registers a file written elsewhere (under a scratch directory) as the output
    /// `path`, checked as [`Staged::file`] checks it.
    pub fn adopt(&mut self, written: &Path, path: &Path) -> Result<(), OutputError> {
        let target = file_target(path)?;
        self.files.push((written.to_owned(), target));
        Ok(())
    }

    /// Puts every output in place: each file is synced, then renamed over its target;
    /// new directories last, so a directory appears with all its files.
    pub fn commit(mut self) -> Result<(), OutputError> {
        for (tmp, _) in &self.files {
            std::fs::File::open(tmp)
                .and_then(|f| f.sync_all())
                .map_err(io_error("syncing", tmp))?;
        }
        // Targets are checked again: one could have become a FIFO or device during the run.
        for (_, target) in &self.files {
            file_target(target)?;
        }
        let files = std::mem::take(&mut self.files);
        for (i, (tmp, target)) in files.iter().enumerate() {
            if let Err(e) = std::fs::rename(tmp, target) {
                self.files = files[i..].to_vec();
                return Err(io_error("renaming to", target)(e));
            }
        }
        let dirs = std::mem::take(&mut self.dirs);
        for (i, (tmp, target)) in dirs.iter().enumerate() {
            if let Ok(Existing::Missing) = existing(target) {
                if let Err(e) = std::fs::rename(tmp, target) {
                    self.dirs = dirs[i..].to_vec();
                    return Err(io_error("renaming to", target)(e));
                }
            } else {
                self.dirs = dirs[i..].to_vec();
                return Err(refused(
                    target,
                    "appeared during the run; nothing was written",
                ));
            }
        }
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        // Best effort: a temporary that cannot be removed is only a hidden file left over.
        for (tmp, _) in &self.files {
            let _ = std::fs::remove_file(tmp);
        }
        for (tmp, _) in &self.dirs {
            let _ = std::fs::remove_dir_all(tmp);
        }
        for tmp in &self.scratch {
            let _ = std::fs::remove_dir_all(tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("leg_dh_output_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn entries(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn dropped_set_leaves_nothing_and_keeps_the_old_file() {
        let d = scratch("drop");
        std::fs::write(d.join("a.txt"), "old").unwrap();
        {
            let mut s = Staged::new();
            s.write(&d.join("a.txt"), b"new").unwrap();
            let sub = s.dir(&d.join("out")).unwrap();
            s.write(&sub.join("b.txt"), b"b").unwrap();
        }
        assert_eq!(entries(&d), ["a.txt"]);
        assert_eq!(std::fs::read_to_string(d.join("a.txt")).unwrap(), "old");
    }

    #[test]
    fn commit_puts_files_and_new_dirs_in_place() {
        let d = scratch("commit");
        std::fs::write(d.join("a.txt"), "old").unwrap();
        let mut s = Staged::new();
        s.write(&d.join("a.txt"), b"new").unwrap();
        let sub = s.dir(&d.join("out")).unwrap();
        s.write(&sub.join("b.txt"), b"b").unwrap();
        s.commit().unwrap();
        assert_eq!(entries(&d), ["a.txt", "out"]);
        assert_eq!(std::fs::read_to_string(d.join("a.txt")).unwrap(), "new");
        assert_eq!(entries(&d.join("out")), ["b.txt"]);
    }

    #[test]
    fn symlink_to_a_file_replaces_the_target_and_keeps_the_link() {
        let d = scratch("link");
        std::fs::write(d.join("real.txt"), "old").unwrap();
        std::os::unix::fs::symlink("real.txt", d.join("link.txt")).unwrap();
        let mut s = Staged::new();
        s.write(&d.join("link.txt"), b"new").unwrap();
        s.commit().unwrap();
        assert!(std::fs::symlink_metadata(d.join("link.txt"))
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read_to_string(d.join("real.txt")).unwrap(), "new");
    }

    #[test]
    fn devices_and_dangling_links_are_refused() {
        let d = scratch("refuse");
        let mut s = Staged::new();
        let e = s.file(Path::new("/dev/null")).unwrap_err().to_string();
        assert!(e.contains("character device"), "{e}");
        std::os::unix::fs::symlink("/dev/full", d.join("full")).unwrap();
        let e = s.file(&d.join("full")).unwrap_err().to_string();
        assert!(
            e.contains("symlink to /dev/full, a character device"),
            "{e}"
        );
        std::os::unix::fs::symlink("missing/x", d.join("dangling")).unwrap();
        let e = s.file(&d.join("dangling")).unwrap_err().to_string();
        assert!(e.contains("cannot be resolved"), "{e}");
        std::fs::write(d.join("f"), "").unwrap();
        assert!(s.dir(&d.join("f")).is_err());
        assert!(s.file(&d).is_err());
    }
}

//! The results folder's lock: one job (`run` or `restart`) at a time writes into a
//! folder. Rank 0 holds an exclusive `flock` on `DIR/.granpack.lock` for the life of the
//! job, and the file names the holder (command, pid, host, start time). The kernel drops
//! the lock of a killed process, so a killed job never leaves the folder stuck: the next
//! job takes the lock, finds the dead holder's line still in the file, and knows that
//! the folder may hold what a killed job left (see [`crate::io::recover`]). A job that
//! ends removes the file.
//!
//! File systems that do not lock files (some network mounts answer `flock` with ENOLCK)
//! fall back to the holder's line: a holder on this host is alive if its process is; a
//! holder on another host is taken as alive, and the message says how to clear it.

use crate::error::{Error, Result};
use std::io::{Read, Seek, Write};
use std::os::unix::fs::MetadataExt;
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};

/// The lock file's name in a results folder (hidden, and not a granpack output: a
/// folder holding only it holds no results).
pub const LOCK_FILE: &str = ".granpack.lock";

/// A held lock; dropping it removes the lock file and releases the lock.
#[derive(Debug)]
pub struct FolderLock {
    file: std::fs::File,
    path: PathBuf,
    /// The line of a job that held the folder and did not end (killed), if any.
    pub dead_holder: Option<String>,
}

/// Who holds a lock, as the lock file's line says: `pid=.. host=.. started=.. command=..`.
#[derive(Debug, Clone, PartialEq)]
struct Holder {
    pid: i64,
    host: String,
    started: u64,
    command: String,
}

impl Holder {
    fn me(command: &str) -> Holder {
        Holder {
            pid: std::process::id() as i64,
            host: hostname(),
            started: now(),
            command: command.to_string(),
        }
    }

    fn line(&self) -> String {
        format!(
            "pid={} host={} started={} command={}\n",
            self.pid, self.host, self.started, self.command
        )
    }

    fn parse(text: &str) -> Option<Holder> {
        let field = |k: &str| {
            text.split_whitespace()
                .find_map(|w| w.strip_prefix(k)?.strip_prefix('='))
        };
        Some(Holder {
            pid: field("pid")?.parse().ok()?,
            host: field("host")?.to_string(),
            started: field("started")?.parse().ok()?,
            command: field("command")?.to_string(),
        })
    }

    /// "granpack run (pid 123 on host node7, started 42 s ago)".
    fn describe(&self) -> String {
        format!(
            "granpack {} (pid {} on host {}, started {} s ago)",
            self.command,
            self.pid,
            self.host,
            now().saturating_sub(self.started)
        )
    }

    /// Whether the holder's process may run: known only on this host (a reused pid
    /// counts as alive: refusing is the safe side); elsewhere assumed.
    fn alive(&self) -> bool {
        if self.host != hostname() {
            return true;
        }
        // SAFETY: signal 0 only asks whether the process exists.
        let asked = unsafe { libc::kill(self.pid as libc::pid_t, 0) };
        asked == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
    }
}

fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for its length; gethostname NUL-terminates within it.
    let ok = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) } == 0;
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    if ok && end > 0 {
        String::from_utf8_lossy(&buf[..end]).into_owned()
    } else {
        "unknown".into()
    }
}

fn now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0)
}

/// Open the lock file for reading and writing, never through a link; `new`: create it,
/// failing if it exists.
fn open_lock(path: &Path, new: bool) -> std::io::Result<std::fs::File> {
    use std::os::unix::fs::OpenOptionsExt;
    let mut o = std::fs::OpenOptions::new();
    o.read(true)
        .write(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK);
    if new {
        o.create_new(true).mode(0o644);
    }
    o.open(path)
}

/// How a refused lock reads: who holds the folder, and what to do. `unsure`: the lock
/// itself is free, but its line names a job on another host, which may run there.
fn held(dir: &Path, holder: &str, unsure: bool) -> Error {
    let who = match Holder::parse(holder) {
        Some(h) => h.describe(),
        None if holder.trim().is_empty() => {
            "another job (starting: its line is not written yet)".into()
        }
        None => format!("another job ({})", holder.trim()),
    };
    let (what, how) = if unsure {
        (
            "may be in use by",
            format!(
                " (its lock names a job on another host, which cannot be checked from here); if that job has ended, remove {}",
                dir.join(LOCK_FILE).display()
            ),
        )
    } else {
        ("is in use by", String::new())
    };
    Error::input(format!(
        "--out {}: the folder {what} {who}; wait for that job to end or choose another --out{how}",
        dir.display()
    ))
}

fn read_line(file: &mut std::fs::File) -> String {
    let mut text = String::new();
    let _ = file.rewind().and_then(|()| file.read_to_string(&mut text));
    text
}

fn cannot_lock(dir: &Path, path: &Path, e: std::io::Error) -> Error {
    Error::input(format!(
        "--out {}: cannot lock the folder ({}): {e}",
        dir.display(),
        path.display()
    ))
}

fn not_ours(dir: &Path, path: &Path) -> Error {
    Error::input(format!(
        "--out {}: {} is not granpack's lock file (a link, a folder or a device); remove it",
        dir.display(),
        path.display()
    ))
}

/// The lock file, created by this job (true) or opened as another left it (false); None
/// if it went away between the two attempts (try again). A file this job creates is its
/// own even where locks do not work (O_EXCL); a link is never followed (it would write the
/// line into its target).
fn open_or_create(dir: &Path, path: &Path) -> Result<Option<(std::fs::File, bool)>> {
    match open_lock(path, true) {
        Ok(f) => Ok(Some((f, true))),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => match open_lock(path, false) {
            Ok(f) => Ok(Some((f, false))),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) if matches!(e.raw_os_error(), Some(libc::ELOOP | libc::EISDIR)) => {
                Err(not_ours(dir, path))
            }
            Err(e) => Err(cannot_lock(dir, path, e)),
        },
        Err(e) => Err(cannot_lock(dir, path, e)),
    }
}

/// flock the file without waiting: Ok(false) once locked, Ok(true) on a file system
/// without locks, an error naming the holder if another job has it.
fn lock_now(file: &mut std::fs::File, dir: &Path, path: &Path) -> Result<bool> {
    // SAFETY: a valid open descriptor.
    let locked = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if locked == 0 {
        return Ok(false);
    }
    let err = std::io::Error::last_os_error();
    match err.raw_os_error() {
        Some(libc::EWOULDBLOCK) => Err(held(dir, &read_line(file), false)),
        Some(libc::ENOLCK) | Some(libc::ENOSYS) | Some(libc::EOPNOTSUPP) | Some(libc::EINVAL) => {
            Ok(true)
        }
        _ => Err(cannot_lock(dir, path, err)),
    }
}

impl FolderLock {
    /// Take the lock of `dir` (which exists) for `command`, or say who holds it (exit 2).
    pub fn acquire(dir: &Path, command: &str) -> Result<FolderLock> {
        let path = dir.join(LOCK_FILE);
        let cannot = |e: std::io::Error| cannot_lock(dir, &path, e);
        loop {
            let Some((mut file, created)) = open_or_create(dir, &path)? else {
                continue;
            };
            if !file.metadata().is_ok_and(|m| m.is_file()) {
                return Err(not_ours(dir, &path));
            }
            let without_flock = lock_now(&mut file, dir, &path)?;
            // The holder before us may have removed the file between our open and our
            // lock (it ends by removing it): then this lock is on a file nobody sees.
            let same = file
                .metadata()
                .is_ok_and(|m| crate::files::space::file_id(&path) == Some((m.dev(), m.ino())));
            if !same {
                continue;
            }
            // The line of the job before: it ended without removing the file (killed),
            // or it still runs where this lock cannot see it (another host of a file
            // system whose locks are local, or one without locks).
            let before = read_line(&mut file);
            if let Some(h) = Holder::parse(&before).filter(|h| !created && h.alive()) {
                let local = h.host == hostname();
                if !local || without_flock {
                    return Err(held(dir, &before, !local));
                }
            }
            let line = Holder::me(command).line();
            file.set_len(0)
                .and_then(|()| file.rewind())
                .and_then(|()| file.write_all(line.as_bytes()))
                .and_then(|()| file.sync_all())
                .map_err(cannot)?;
            let dead_holder = (!before.trim().is_empty()).then(|| before.trim().to_string());
            return Ok(FolderLock {
                file,
                path,
                dead_holder,
            });
        }
    }

    /// Who holds `dir`'s lock now ("granpack run (pid ...)"), without taking it or
    /// touching its file; None if nobody does or it cannot be told. For a message only:
    /// a job that cannot read its input may be racing the job that writes it.
    pub fn holder_now(dir: &Path) -> Option<String> {
        let path = dir.join(LOCK_FILE);
        let mut file = open_lock(&path, false).ok()?;
        // SAFETY: a valid open descriptor. A shared lock conflicts with the holder's
        // exclusive one and with nothing else; it is released when `file` closes.
        let free = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_SH | libc::LOCK_NB) } == 0;
        if free || std::io::Error::last_os_error().raw_os_error() != Some(libc::EWOULDBLOCK) {
            return None;
        }
        let line = read_line(&mut file);
        Some(Holder::parse(&line).map_or_else(|| "another job".to_string(), |h| h.describe()))
    }

    /// What the folder's dead holder was, for a log line ("granpack run (pid ...)").
    pub fn describe_dead(&self) -> Option<String> {
        self.dead_holder.as_deref().map(|l| {
            Holder::parse(l)
                .map(|h| h.describe())
                .unwrap_or_else(|| l.to_string())
        })
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        // Removed while still held: a job waiting on this file finds it gone and retries.
        let _ = std::fs::remove_file(&self.path);
        // SAFETY: a valid open descriptor; closing it would release the lock as well.
        unsafe { libc::flock(self.file.as_raw_fd(), libc::LOCK_UN) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_lock_names_its_holder_and_a_dead_one_is_taken_over() {
        let dir = crate::files::test_folder("lock");
        let first = FolderLock::acquire(&dir, "run").unwrap();
        assert_eq!(first.dead_holder, None);
        // flock locks are per open file: a second open in this process is refused too.
        let e = FolderLock::acquire(&dir, "restart")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("the folder is in use by granpack run (pid ")
                && e.contains(&format!("on host {}", hostname())),
            "{e}"
        );
        let now = FolderLock::holder_now(&dir).expect("held");
        assert!(now.starts_with("granpack run (pid "), "{now}");
        drop(first);
        assert_eq!(FolderLock::holder_now(&dir), None);
        assert!(
            !dir.join(LOCK_FILE).exists(),
            "an ended job removes its lock"
        );
        // A killed holder's line stays in the file, without the lock.
        let dead = format!("pid={} host={} started=1 command=run", i32::MAX, hostname());
        std::fs::write(dir.join(LOCK_FILE), format!("{dead}\n")).unwrap();
        let next = FolderLock::acquire(&dir, "run").unwrap();
        assert_eq!(next.dead_holder.as_deref(), Some(dead.as_str()));
        let said = next.describe_dead().unwrap();
        assert!(
            said.starts_with(&format!("granpack run (pid {} on host", i32::MAX)),
            "{said}"
        );
        drop(next);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_link_or_folder_in_the_lock_files_place_is_refused_and_left_alone() {
        let dir = crate::files::test_folder("lock-link");
        let target = dir.join("precious.txt");
        std::fs::write(&target, "mine").unwrap();
        std::os::unix::fs::symlink(&target, dir.join(LOCK_FILE)).unwrap();
        let e = FolderLock::acquire(&dir, "run").unwrap_err().to_string();
        assert!(e.contains("is not granpack's lock file"), "{e}");
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "mine");
        std::fs::remove_file(dir.join(LOCK_FILE)).unwrap();
        std::fs::create_dir(dir.join(LOCK_FILE)).unwrap();
        let e = FolderLock::acquire(&dir, "run").unwrap_err().to_string();
        assert!(e.contains("is not granpack's lock file"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_dead_looking_holder_on_another_host_is_not_taken_over() {
        let dir = crate::files::test_folder("lock-far");
        std::fs::write(
            dir.join(LOCK_FILE),
            "pid=7 host=another-node started=1 command=run\n",
        )
        .unwrap();
        let e = FolderLock::acquire(&dir, "run").unwrap_err().to_string();
        assert!(
            e.contains("may be in use by granpack run (pid 7 on host another-node")
                && e.contains("if that job has ended, remove"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn without_flock_a_live_holder_on_this_host_is_seen_by_its_process() {
        let me = Holder::me("run");
        assert!(me.alive());
        assert_eq!(Holder::parse(&me.line()), Some(me.clone()));
        let gone = Holder {
            pid: i32::MAX as i64,
            ..me.clone()
        };
        assert!(!gone.alive());
        let elsewhere = Holder {
            host: "another-node".into(),
            ..gone
        };
        assert!(
            elsewhere.alive(),
            "a holder on another host cannot be checked"
        );
    }
}

//! File output primitives shared by the reports, the HTML page and the figures.
//!
//! - Every file is written to a temporary name unique to the process and the call, in the same
//!   folder, and renamed into place: a run killed midway never leaves a complete-looking but
//!   partial file, and two threads writing the same name never share a temporary file.
//! - A result folder is an [`OutputDir`]: locked against a second writer; when it replaces an
//!   earlier result (`--force`) it is built in a sibling staging folder and swapped in at the
//!   end, so a killed run leaves the old complete result, never a mix. Each result names a
//!   *marker* file (`summary.json`, `comparison.json`, `suite.csv`) that is written last: its
//!   presence means the result is complete.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Distinguishes the temporary files of one process.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A name for a temporary sibling of `name`, unique to this process and call.
pub(crate) fn temp_name(name: &str, what: &str) -> String {
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    format!(".{name}.{what}-{}-{n}", std::process::id())
}

/// Writes `bytes` to `path` atomically (temporary file + rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(temp_name(&name, "tmp"));
    let write = || -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// Creates `dir` (and parents), naming it in the error if that fails.
pub fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// Whether process `pid` is alive (Linux: `/proc/PID/stat` exists and is not a zombie;
/// elsewhere assumed alive, so a stale lock must be removed by hand there).
fn process_alive(pid: u32) -> bool {
    if !cfg!(target_os = "linux") {
        return true;
    }
    match std::fs::read_to_string(Path::new("/proc").join(pid.to_string()).join("stat")) {
        // "PID (name) STATE ...": the state follows the last ')'.
        Ok(stat) => !matches!(
            stat.rsplit(')')
                .next()
                .map(str::trim_start)
                .and_then(|r| r.chars().next()),
            Some('Z' | 'X')
        ),
        Err(_) => false,
    }
}

/// Cleans up after a run of process `pid` that was killed while writing `target`: puts back
/// an old result it had moved aside (killed between the two renames of a commit), removes
/// its staging folders and the temporary files it left in `target`.
fn recover_from(pid: u32, target: &Path, parent: &Path, name: &str) {
    let entries = |dir: &Path| -> Vec<PathBuf> {
        std::fs::read_dir(dir)
            .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
            .unwrap_or_default()
    };
    let file_name = |p: &Path| {
        p.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let staging = format!(".{name}.staging-{pid}-");
    let old = format!(".{name}.old-{pid}-");
    for p in entries(parent) {
        let n = file_name(&p);
        if n.starts_with(&old) {
            if target.exists() {
                let _ = std::fs::remove_dir_all(&p);
            } else {
                let _ = std::fs::rename(&p, target);
            }
        } else if n.starts_with(&staging) {
            let _ = std::fs::remove_dir_all(&p);
        }
    }
    let tmp = format!(".tmp-{pid}-");
    for dir in std::iter::once(target.to_path_buf()).chain(entries(target).into_iter().filter(|p| p.is_dir())) {
        for p in entries(&dir) {
            let n = file_name(&p);
            if n.starts_with('.') && n.contains(&tmp) {
                let _ = std::fs::remove_file(&p);
            }
        }
    }
}

/// A result folder being written (module docs): lock, optional staging folder, commit.
#[derive(Debug)]
pub struct OutputDir {
    /// Where the result ends up.
    target: PathBuf,
    /// Where it is written now (the target, or a sibling staging folder).
    work: PathBuf,
    /// The lock file beside the target.
    lock: PathBuf,
    committed: bool,
}

impl OutputDir {
    /// Opens `dir` for a result whose completeness `marker` (a file name in it) shows.
    /// Refuses a folder another live process is writing (the lock `.NAME.lock` beside it; a
    /// lock left by a killed run is taken over), and an earlier complete result unless
    /// `force`; with `force` the new result is built in a staging folder beside it.
    pub fn create(dir: &Path, marker: &str, force: bool) -> Result<Self> {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".to_string());
        let parent = match dir.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        create_dir(&parent)?;
        let lock = parent.join(format!(".{name}.lock"));
        if let Some(dead) = Self::take_lock(&lock, dir)? {
            recover_from(dead, dir, &parent, &name);
        }
        let complete = dir.join(marker).exists();
        if complete && !force {
            let _ = std::fs::remove_file(&lock);
            return Err(Error::Usage(format!(
                "{} already holds results ({marker}); pass --force to overwrite them or choose another --out",
                dir.display()
            )));
        }
        let non_empty = std::fs::read_dir(dir).is_ok_and(|mut d| d.next().is_some());
        // A folder named by its own path (`.`, `..`, `/`) cannot be swapped: written in place.
        let named = dir.file_name().is_some();
        let work = if force && non_empty && named {
            parent.join(temp_name(&name, "staging"))
        } else {
            dir.to_path_buf()
        };
        if let Err(e) = create_dir(&work) {
            let _ = std::fs::remove_file(&lock);
            return Err(e);
        }
        Ok(Self {
            target: dir.to_path_buf(),
            work,
            lock,
            committed: false,
        })
    }

    /// Takes the lock; returns the PID of a killed run whose lock it took over.
    fn take_lock(lock: &Path, dir: &Path) -> Result<Option<u32>> {
        let mut dead = None;
        for _ in 0..2 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(lock) {
                Ok(mut f) => {
                    let _ = writeln!(f, "{}", std::process::id());
                    return Ok(dead);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(lock)
                        .ok()
                        .and_then(|t| t.trim().parse::<u32>().ok());
                    match holder {
                        Some(pid) if process_alive(pid) => {
                            return Err(Error::Usage(format!(
                                "{} is being written by another brakeblend run (process {pid}, lock {}); wait for it or choose another --out",
                                dir.display(),
                                lock.display()
                            )))
                        }
                        // No PID yet: another run created it this instant.
                        None if std::fs::metadata(lock)
                            .and_then(|m| m.modified())
                            .is_ok_and(|t| t.elapsed().is_ok_and(|age| age.as_secs_f64() < 2.0)) =>
                        {
                            return Err(Error::Usage(format!(
                                "{} is being opened by another brakeblend run (lock {}); choose another --out",
                                dir.display(),
                                lock.display()
                            )))
                        }
                        // A killed run's lock: take it over.
                        _ => {
                            dead = holder;
                            let _ = std::fs::remove_file(lock);
                        }
                    }
                }
                Err(e) => return Err(Error::io(lock, e)),
            }
        }
        Err(Error::Usage(format!(
            "cannot lock {} ({}): another run keeps taking it",
            dir.display(),
            lock.display()
        )))
    }

    /// Where to write the result's files now.
    pub fn path(&self) -> &Path {
        &self.work
    }

    /// The folder the result ends up in.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Finishes the result: a staging folder replaces the old result (the old one moved
    /// aside, then removed), and the lock is released.
    pub fn commit(mut self) -> Result<()> {
        if self.work != self.target {
            let name = self
                .target
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let old = self.target.with_file_name(temp_name(&name, "old"));
            std::fs::rename(&self.target, &old).map_err(|e| Error::io(&self.target, e))?;
            if let Err(e) = std::fs::rename(&self.work, &self.target) {
                // Put the old result back rather than leave none.
                let _ = std::fs::rename(&old, &self.target);
                return Err(Error::io(&self.target, e));
            }
            let _ = std::fs::remove_dir_all(&old);
        }
        self.committed = true;
        let _ = std::fs::remove_file(&self.lock);
        Ok(())
    }
}

impl Drop for OutputDir {
    /// A result given up on (an error): its staging folder is removed, the lock released.
    fn drop(&mut self) {
        if !self.committed {
            if self.work != self.target {
                let _ = std::fs::remove_dir_all(&self.work);
            }
            let _ = std::fs::remove_file(&self.lock);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_forced_result_is_built_aside_and_swapped_in_whole() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("run");
        let first = OutputDir::create(&out, "summary.json", false).unwrap();
        write_atomic(&first.path().join("a.csv"), b"old").unwrap();
        write_atomic(&first.path().join("summary.json"), b"{}").unwrap();
        first.commit().unwrap();
        // Complete: refused without --force.
        let e = OutputDir::create(&out, "summary.json", false).unwrap_err().to_string();
        assert!(e.contains("--force"), "{e}");
        // With --force the old result stays whole until the commit.
        let second = OutputDir::create(&out, "summary.json", true).unwrap();
        assert_ne!(second.path(), out.as_path());
        write_atomic(&second.path().join("b.csv"), b"new").unwrap();
        assert_eq!(std::fs::read(out.join("a.csv")).unwrap(), b"old");
        assert!(!out.join("b.csv").exists());
        second.commit().unwrap();
        assert!(!out.join("a.csv").exists(), "nothing of the old result is mixed in");
        assert_eq!(std::fs::read(out.join("b.csv")).unwrap(), b"new");
        // Nothing left beside it: no lock, no staging, no old copy.
        let names: Vec<_> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("run")], "{names:?}");
    }

    #[test]
    fn a_second_writer_is_refused_and_an_abandoned_result_leaves_the_old_one() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("run");
        let first = OutputDir::create(&out, "summary.json", false).unwrap();
        let e = OutputDir::create(&out, "summary.json", true).unwrap_err().to_string();
        assert!(
            e.contains("another brakeblend run") && e.contains(&std::process::id().to_string()),
            "{e}"
        );
        write_atomic(&first.path().join("summary.json"), b"{}").unwrap();
        first.commit().unwrap();
        // A forced run that fails (dropped without commit) leaves the old result untouched.
        let failed = OutputDir::create(&out, "summary.json", true).unwrap();
        let staging = failed.path().to_path_buf();
        write_atomic(&staging.join("summary.json"), b"{\"half\": 1}").unwrap();
        drop(failed);
        assert!(!staging.exists());
        assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), b"{}");
    }

    #[test]
    fn a_dead_process_lock_is_taken_over() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("run");
        // A lock a killed run left behind (4294967295 is above any Linux pid_max).
        std::fs::write(d.path().join(".run.lock"), "4294967295\n").unwrap();
        let o = OutputDir::create(&out, "summary.json", false).unwrap();
        o.commit().unwrap();
        assert!(!d.path().join(".run.lock").exists());
    }

    #[test]
    fn a_run_killed_mid_commit_gets_its_old_result_back_and_its_leftovers_removed() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("run");
        // The state a kill between the commit's two renames leaves: the old result moved
        // aside, the new one still in staging, a temporary file, and the dead run's lock.
        let dead = 4_294_967_295_u32;
        let old = d.path().join(format!(".run.old-{dead}-3"));
        std::fs::create_dir(&old).unwrap();
        std::fs::write(old.join("summary.json"), "{}").unwrap();
        let staging = d.path().join(format!(".run.staging-{dead}-1"));
        std::fs::create_dir(&staging).unwrap();
        std::fs::write(staging.join("summary.json"), "{\"new\": 1}").unwrap();
        std::fs::write(d.path().join(".run.lock"), format!("{dead}\n")).unwrap();
        let o = OutputDir::create(&out, "summary.json", false);
        // The old result is back, complete, so a run without --force is refused ...
        let e = o.unwrap_err().to_string();
        assert!(e.contains("--force"), "{e}");
        assert_eq!(std::fs::read(out.join("summary.json")).unwrap(), b"{}");
        assert!(!staging.exists() && !old.exists());
        // ... and a temporary file a killed in-place run left is removed on takeover.
        std::fs::write(out.join(format!(".timeseries.csv.tmp-{dead}-7")), "partial").unwrap();
        std::fs::write(d.path().join(".run.lock"), format!("{dead}\n")).unwrap();
        OutputDir::create(&out, "summary.json", true).unwrap().commit().unwrap();
        assert!(!out.join(format!(".timeseries.csv.tmp-{dead}-7")).exists());
    }

    #[test]
    fn temporary_names_never_repeat() {
        let a = temp_name("x.csv", "tmp");
        let b = temp_name("x.csv", "tmp");
        assert_ne!(a, b);
        assert!(a.starts_with(".x.csv.tmp-"), "{a}");
    }
}

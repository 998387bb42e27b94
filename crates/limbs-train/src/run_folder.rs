//! Run folders that one run owns: an OS file lock (`.lock`, released by the OS when the
//! process dies) held for the whole run, a fresh run refused in a folder that already holds
//! one (unless asked to overwrite it), and the check that a resumed run's `config.toml` still
//! says what its checkpoint says.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use crate::config::TrainConfig;
use crate::{io_err, TrainError};

/// Name of the lock file inside a run folder.
pub const LOCK_FILE: &str = ".lock";

/// How often, and how far apart, a busy run-folder lock is tried again before it is taken
/// for another run's (half a second in all).
const LOCK_RETRIES: u32 = 50;
const LOCK_RETRY_WAIT: std::time::Duration = std::time::Duration::from_millis(10);

/// An exclusive lock on a run folder, held until it is dropped (or the process ends).
#[derive(Debug)]
pub struct RunLock {
    _file: File,
    dir: PathBuf,
}

impl RunLock {
    /// The locked folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

fn folder_err(dir: &Path, message: impl Into<String>) -> TrainError {
    TrainError::RunFolder {
        path: dir.display().to_string(),
        message: message.into(),
    }
}

/// Creates `dir` if needed and locks it for this process; an error names the process that
/// holds it.
pub fn lock(dir: &Path) -> Result<RunLock, TrainError> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let path = dir.join(LOCK_FILE);
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| io_err(&path, e))?;
    // A lock released a moment ago can still be held by a child this process is forking
    // (a `git` it runs: the child keeps the lock file's description until it execs), so a
    // busy lock is tried again for a short while before it counts as another run's.
    let mut tries = 0;
    let busy = loop {
        match file.try_lock() {
            Err(TryLockError::WouldBlock) if tries < LOCK_RETRIES => {
                tries += 1;
                std::thread::sleep(LOCK_RETRY_WAIT);
            }
            other => break other,
        }
    };
    match busy {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut holder = String::new();
            file.read_to_string(&mut holder).ok();
            return Err(folder_err(
                dir,
                format!(
                    "in use by another run (process {}); wait for it to end or train into another folder",
                    holder.trim()
                ),
            ));
        }
        Err(TryLockError::Error(e)) => return Err(io_err(&path, e)),
    }
    file.set_len(0)
        .and_then(|()| file.rewind())
        .and_then(|()| write!(file, "{}", std::process::id()))
        .map_err(|e| io_err(&path, e))?;
    Ok(RunLock {
        _file: file,
        dir: dir.to_path_buf(),
    })
}

/// What a folder holds besides its lock file, sorted.
fn contents(dir: &Path) -> Result<Vec<PathBuf>, TrainError> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| io_err(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.file_name().is_none_or(|n| n != LOCK_FILE))
        .collect();
    out.sort();
    Ok(out)
}

/// The files a run writes into its folder (besides [`LOCK_FILE`]): what `--overwrite` may
/// remove. The trainer writes the first nine, `limbs train` draws the curves.
pub const RUN_FILES: &[&str] = &[
    "config.toml",
    "command.txt",
    "metrics.csv",
    "metrics.jsonl",
    "eval.csv",
    "eval.jsonl",
    "checkpoint.safetensors",
    "final.safetensors",
    "best.safetensors",
    "curves.png",
    "curves.svg",
];

/// Whether `path` is a plain file a run writes: one of [`RUN_FILES`], or the temporary
/// file of one that a killed write left ([`limbs_sim::files::temporary_path`], or the
/// `<name>.tmp` of checkpoints written before it).
pub fn is_run_file(path: &Path) -> bool {
    let plain = std::fs::symlink_metadata(path).is_ok_and(|m| m.is_file());
    let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
        return false;
    };
    let temporary_of =
        |f: &str| name == format!("{f}.tmp") || limbs_sim::files::is_temporary_of(name, f);
    plain && RUN_FILES.iter().any(|f| name == *f || temporary_of(f))
}

/// Locks `dir` for a fresh run. A folder already holding anything is refused, unless
/// `overwrite`, which removes the run's files first (under the lock); a folder holding
/// anything else (a file no run writes, a sub-folder, a link) is refused even then, naming
/// it, so that `--overwrite` never deletes what is not a run's.
pub fn claim_fresh(dir: &Path, overwrite: bool) -> Result<RunLock, TrainError> {
    let lock = lock(dir)?;
    let held = contents(dir)?;
    if held.is_empty() {
        return Ok(lock);
    }
    if !overwrite {
        let names: Vec<String> = held
            .iter()
            .take(4)
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
            .collect();
        return Err(folder_err(
            dir,
            format!(
                "already holds a run ({}{}); continue it with `--resume {}`, pick another --name, or pass --overwrite to replace it",
                names.join(", "),
                if held.len() > 4 { ", ..." } else { "" },
                dir.display()
            ),
        ));
    }
    let foreign: Vec<String> = held
        .iter()
        .filter(|p| !is_run_file(p))
        .map(|p| p.display().to_string())
        .collect();
    if !foreign.is_empty() {
        return Err(folder_err(
            dir,
            format!(
                "holds what no run writes ({}{}); --overwrite replaces only a run's own files ({}): move the rest away, or train into another folder",
                foreign.iter().take(4).cloned().collect::<Vec<_>>().join(", "),
                if foreign.len() > 4 { ", ..." } else { "" },
                RUN_FILES.join(", ")
            ),
        ));
    }
    for p in held {
        std::fs::remove_file(&p).map_err(|e| io_err(&p, e))?;
    }
    Ok(lock)
}

/// Every leaf of a TOML document as (dotted key, value as TOML), in document order.
pub fn toml_leaves(v: &toml::Value) -> Vec<(String, String)> {
    let mut out = Vec::new();
    leaves("", v, &mut out);
    out
}

/// [`toml_leaves`] of `v` under `prefix`, appended to `out`.
fn leaves(prefix: &str, v: &toml::Value, out: &mut Vec<(String, String)>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaves(&key, v, out);
            }
        }
        other => out.push((prefix.to_string(), other.to_string())),
    }
}

/// The dotted fields in which `b` differs from `a`, each as `field (a → b)`.
pub fn config_differences(a: &TrainConfig, b: &TrainConfig) -> Vec<String> {
    let flat = |c: &TrainConfig| {
        toml_leaves(&toml::Value::try_from(c).expect("serialisable"))
            .into_iter()
            .collect::<std::collections::BTreeMap<_, _>>()
    };
    let (fa, fb) = (flat(a), flat(b));
    let keys: std::collections::BTreeSet<&String> = fa.keys().chain(fb.keys()).collect();
    keys.into_iter()
        .filter(|k| fa.get(*k) != fb.get(*k))
        .map(|k| {
            let show = |m: &std::collections::BTreeMap<String, String>| {
                m.get(k).cloned().unwrap_or_else(|| "absent".into())
            };
            format!("{k} ({} → {})", show(&fa), show(&fb))
        })
        .collect()
}

/// Checks that the run folder's `config.toml` says what the checkpoint's config says (a
/// run resumes as it was started); rewrites it when it is missing.
pub fn check_resumed_config(dir: &Path, checkpoint: &TrainConfig) -> Result<(), TrainError> {
    let path = dir.join("config.toml");
    let text = match crate::read_config_text(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return limbs_sim::files::write_bytes_atomic(
                &path,
                checkpoint.to_toml_string().as_bytes(),
            )
            .map_err(|e| io_err(&path, e));
        }
        Err(e) => return Err(io_err(&path, e)),
    };
    let edited = TrainConfig::from_toml_str(&text, &path.display().to_string()).map_err(|e| {
        folder_err(
            dir,
            format!("config.toml no longer reads ({e}); a run resumes with the config its checkpoint stores: remove config.toml to have it rewritten"),
        )
    })?;
    let diff = config_differences(checkpoint, &edited);
    if diff.is_empty() {
        return Ok(());
    }
    Err(folder_err(
        dir,
        format!(
            "config.toml differs from the config stored in checkpoint.safetensors in {}: {}. A run resumes as it was started: undo the edit (or remove config.toml to have it rewritten), or start a new run with the new config",
            if diff.len() == 1 { "one field" } else { "these fields" },
            diff.join("; ")
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("limbs-run-folder-{name}-{}", std::process::id()));
        std::fs::remove_dir_all(&d).ok();
        d
    }

    #[test]
    fn a_locked_folder_is_refused_until_the_lock_is_dropped() {
        let d = tmp("lock");
        let held = lock(&d).unwrap();
        let e = lock(&d).unwrap_err().to_string();
        assert!(
            e.contains("in use by another run") && e.contains(&std::process::id().to_string()),
            "{e}"
        );
        drop(held);
        lock(&d).unwrap();
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn a_fresh_run_refuses_a_used_folder_unless_overwriting() {
        let d = tmp("fresh");
        drop(claim_fresh(&d, false).unwrap());
        // Only the lock file: still empty.
        drop(claim_fresh(&d, false).unwrap());
        std::fs::write(d.join("metrics.csv"), "x").unwrap();
        std::fs::write(d.join(".tmp-123-final.safetensors"), "x").unwrap();
        let e = claim_fresh(&d, false).unwrap_err().to_string();
        assert!(
            e.contains("already holds a run")
                && e.contains("--resume")
                && e.contains("--overwrite"),
            "{e}"
        );
        assert!(d.join("metrics.csv").exists());
        drop(claim_fresh(&d, true).unwrap());
        assert!(!d.join("metrics.csv").exists() && !d.join(".tmp-123-final.safetensors").exists());
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn overwriting_refuses_a_folder_holding_what_no_run_writes() {
        for foreign in [
            "notes.txt",
            "plots",
            ".tmp-x-final.safetensors",
            "metrics.csv.bak",
        ] {
            let d = tmp("foreign");
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join("metrics.csv"), "x").unwrap();
            if foreign == "plots" {
                std::fs::create_dir_all(d.join(foreign)).unwrap();
            } else {
                std::fs::write(d.join(foreign), "mine").unwrap();
            }
            let e = claim_fresh(&d, true).unwrap_err().to_string();
            assert!(
                e.contains("no run writes") && e.contains(foreign),
                "{foreign}: {e}"
            );
            assert!(
                d.join(foreign).exists() && d.join("metrics.csv").exists(),
                "{foreign}: nothing removed"
            );
            std::fs::remove_dir_all(&d).ok();
        }
    }

    #[test]
    fn differences_name_every_changed_field() {
        let a = TrainConfig::default();
        let mut b = a.clone();
        b.ppo.lr = 6e-5;
        b.env.scenario = "locomotion".into();
        let d = config_differences(&a, &b);
        assert_eq!(d.len(), 2, "{d:?}");
        assert!(
            d[0].starts_with("env.scenario (\"standup\" → \"locomotion\")"),
            "{d:?}"
        );
        assert!(d[1].starts_with("ppo.lr (0.0003 → 0.00006)"), "{d:?}");
        assert!(config_differences(&a, &a).is_empty());
    }

    #[test]
    fn an_edited_config_toml_is_an_error_naming_the_field() {
        let d = tmp("edited");
        std::fs::create_dir_all(&d).unwrap();
        let cfg = TrainConfig::default();
        // Missing: rewritten.
        check_resumed_config(&d, &cfg).unwrap();
        check_resumed_config(&d, &cfg).unwrap();
        let text = std::fs::read_to_string(d.join("config.toml")).unwrap();
        std::fs::write(
            d.join("config.toml"),
            text.replace("total_steps = 200000", "total_steps = 400000"),
        )
        .unwrap();
        let e = check_resumed_config(&d, &cfg).unwrap_err().to_string();
        assert!(e.contains("total_steps (200000 → 400000)"), "{e}");
        std::fs::write(d.join("config.toml"), "ppo = 3").unwrap();
        let e = check_resumed_config(&d, &cfg).unwrap_err().to_string();
        assert!(e.contains("no longer reads"), "{e}");
        std::fs::remove_dir_all(&d).ok();
    }
}

//! Reading users' files with a size limit, and writing outputs so that a failed write never
//! replaces a good file.
//!
//! Every file the project reads goes through [`read_limited`] with one of the limits below
//! (the README lists them): a path to `/dev/zero`, a fifo or a runaway log is refused once
//! the limit is passed instead of growing memory until the kernel steps in. Every output
//! file goes through [`write_atomic`]: the bytes go to a temporary file beside the target,
//! which is renamed over it only once it is complete, so a full disk or a crash leaves the
//! old file as it was (and no temporary behind).

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// Scenario files, training configs and a run's `config.toml`: 16 MiB.
pub const MAX_CONFIG_BYTES: u64 = 16 << 20;
/// Checkpoints (`*.safetensors`): 1 GiB.
pub const MAX_CHECKPOINT_BYTES: u64 = 1 << 30;
/// Logs (`metrics.jsonl`, `eval.jsonl`, their CSVs) and suite cell files: 1 GiB.
pub const MAX_LOG_BYTES: u64 = 1 << 30;

/// The whole of `path`, refused with [`std::io::ErrorKind::InvalidData`] (its message names
/// the limit and `what` the file is) when it holds more than `limit` bytes. Reads at most
/// `limit + 1` bytes whatever the file claims to be.
pub fn read_limited(path: &Path, limit: u64, what: &str) -> std::io::Result<Vec<u8>> {
    let file = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(limit, what));
    }
    Ok(bytes)
}

/// [`read_limited`] as UTF-8 text (invalid UTF-8 is [`std::io::ErrorKind::InvalidData`]).
pub fn read_text_limited(path: &Path, limit: u64, what: &str) -> std::io::Result<String> {
    String::from_utf8(read_limited(path, limit, what)?).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text ({e})"),
        )
    })
}

/// The error of a file over its limit.
pub fn too_large(limit: u64, what: &str) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::InvalidData,
        format!(
            "holds more than {limit} bytes ({}), the limit for {what}",
            human_bytes(limit)
        ),
    )
}

/// `16 MiB`, `1 GiB`: a limit as people read it.
fn human_bytes(b: u64) -> String {
    match b {
        b if b >= 1 << 30 && b % (1 << 30) == 0 => format!("{} GiB", b >> 30),
        b if b >= 1 << 20 && b % (1 << 20) == 0 => format!("{} MiB", b >> 20),
        b => format!("{b} bytes"),
    }
}

/// The temporary file that [`write_atomic`] fills before renaming it to `path`: a hidden
/// name beside it (so the rename stays on one file system) that ends in `path`'s own name,
/// extension included (a tool that picks its format by extension still can).
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    path.with_file_name(format!(".tmp-{}-{name}", std::process::id()))
}

/// Whether the file name `name` is a [`temporary_path`] of a file named `target` (of any
/// process): what a killed write leaves behind.
pub fn is_temporary_of(name: &str, target: &str) -> bool {
    name.strip_prefix(".tmp-")
        .and_then(|rest| rest.split_once('-'))
        .is_some_and(|(pid, rest)| {
            !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()) && rest == target
        })
}

/// Replaces `path` with a file that `produce` writes at the path it is given, atomically:
/// `produce` writes a temporary file beside `path` ([`temporary_path`]), which is synced
/// and renamed over `path` only when `produce` succeeded. On any error the temporary file
/// is removed and `path` is left as it was. A link to a file replaces the file it points to
/// (the link stays); a path that is no regular file (`/dev/stdout`, a fifo) is handed to
/// `produce` itself, as there is nothing to replace. `io` turns this function's own I/O
/// errors into `produce`'s error type.
pub fn replace_atomically<E>(
    path: &Path,
    produce: impl FnOnce(&Path) -> Result<(), E>,
    io: impl Fn(std::io::Error) -> E,
) -> Result<(), E> {
    let target = match std::fs::metadata(path) {
        Ok(m) if !m.is_file() => return produce(path),
        Ok(_) => std::fs::canonicalize(path).map_err(&io)?,
        Err(_) => path.to_path_buf(),
    };
    let tmp = temporary_path(&target);
    let written = produce(&tmp).and_then(|()| {
        std::fs::File::open(&tmp)
            .and_then(|f| f.sync_all())
            .and_then(|()| std::fs::rename(&tmp, &target))
            .map_err(&io)
    });
    if written.is_err() {
        std::fs::remove_file(&tmp).ok();
    }
    written
}

/// Writes `path` through `fill`, atomically ([`replace_atomically`]): `fill` writes into
/// the temporary file, which replaces `path` only when all of it succeeded.
pub fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    replace_atomically(
        path,
        |at| {
            let mut w = std::io::BufWriter::new(
                std::fs::OpenOptions::new()
                    .write(true)
                    .create(true)
                    .truncate(true)
                    .open(at)?,
            );
            fill(&mut w)?;
            w.flush()
        },
        |e| e,
    )
}

/// [`write_atomic`] of a byte buffer.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic(path, |w| w.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("limbs-files-{name}-{}", std::process::id()));
        std::fs::remove_dir_all(&d).ok();
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_file_over_its_limit_is_refused_without_reading_it_whole() {
        let d = tmp_dir("limit");
        let p = d.join("big.toml");
        std::fs::write(&p, vec![b'a'; 101]).unwrap();
        let e = read_limited(&p, 100, "test files").unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::InvalidData);
        assert!(e.to_string().contains("100 bytes") && e.to_string().contains("test files"));
        assert_eq!(read_limited(&p, 101, "test files").unwrap().len(), 101);
        // An endless device stops at the limit.
        #[cfg(unix)]
        {
            let e = read_limited(Path::new("/dev/zero"), 1 << 20, "configs").unwrap_err();
            assert!(e.to_string().contains("1 MiB"), "{e}");
        }
        std::fs::remove_dir_all(&d).ok();
    }

    #[cfg(unix)]
    #[test]
    fn a_link_keeps_pointing_at_the_replaced_file_and_devices_are_written_directly() {
        let d = tmp_dir("link");
        let real = d.join("real.json");
        std::fs::write(&real, "old").unwrap();
        let link = d.join("link.json");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        write_bytes_atomic(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read_to_string(&real).unwrap(), "new");
        write_bytes_atomic(Path::new("/dev/null"), b"gone").unwrap();
        assert!(
            !std::fs::metadata("/dev/null").unwrap().is_file(),
            "the device stays"
        );
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let d = tmp_dir("atomic");
        let p = d.join("out.json");
        std::fs::write(&p, "good").unwrap();
        let e = write_atomic(&p, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert!(e.to_string().contains("disk full"));
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "good");
        assert_eq!(
            std::fs::read_dir(&d).unwrap().count(),
            1,
            "no temporary left"
        );
        write_bytes_atomic(&p, b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(&d).ok();
    }
}

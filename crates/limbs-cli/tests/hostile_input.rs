//! Hostile input to the `limbs` binary: each case ends in an error that names the field,
//! option or file (exit code 1 from the command, 2 from clap; never 0 for an error and
//! never 101, a panic), and leaves no folder or file behind or damaged.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn limbs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_limbs"))
        .args(args)
        .output()
        .expect("run limbs")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("limbs-hostile-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The command failed cleanly (exit 1 or 2) and its message names every one of `words`.
fn refused(out: &Output, words: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    let code = out.status.code();
    assert!(
        matches!(code, Some(1) | Some(2)),
        "exit {code:?} (expected an error, not a success or a panic): {stderr}"
    );
    for w in words {
        assert!(stderr.contains(w), "`{w}` not named in: {stderr}");
    }
}

/// The folders and files directly under `dir`, by name.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|r| {
            r.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// A tiny training run's arguments into `runs` (a few seconds in the dev profile).
fn tiny_train<'a>(runs: &'a str, name: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
        "train",
        "--quiet",
        "--runs-dir",
        runs,
        "--name",
        name,
        "--set",
        "total_steps=256",
        "--set",
        "ppo.steps_per_update=128",
        "--set",
        "env.num_envs=2",
        "--set",
        "ppo.minibatches=2",
        "--set",
        "ppo.epochs=1",
        "--set",
        "eval.episodes=1",
        "--set",
        "eval.steps=10",
        "--set",
        "policy.hidden=8",
        "--set",
        "env.overrides=[\"episode.num_limbs=2\", \"episode.max_steps=40\"]",
    ];
    v.extend_from_slice(extra);
    v
}

#[test]
fn out_of_range_numbers_are_refused_before_any_folder_is_claimed() {
    let runs = scratch("ranges");
    let r = runs.to_str().unwrap();
    for (set, field) in [
        ("env.threads=2000", "env.threads"),
        ("eval.steps=36000001", "eval.steps"),
        ("eval.episodes=1000000000", "eval.episodes"),
    ] {
        let out = limbs(&tiny_train(r, "t", &["--set", set]));
        refused(&out, &[field]);
        assert!(
            listing(&runs).is_empty(),
            "{set}: left {:?}",
            listing(&runs)
        );
    }
    // A line break smuggling a second setting.
    let out = limbs(&tiny_train(r, "t", &["--set", "ppo.lr=1e-4\nppo.clip=3"]));
    refused(&out, &["ppo.lr", "one line"]);
    assert!(listing(&runs).is_empty());
    for args in [
        &["bench", "--threads", "2000"][..],
        &["bench", "--repeats", "0"],
        &["eval", "--episodes", "1000000000"],
        &["eval", "--steps", "36000001"],
        &["suite", "--jobs", "0"],
        &["record", "--steps", "100000"],
        &["render", "x.json", "--out", "x.gif", "--supersample", "9"],
    ] {
        let out = limbs(args);
        let option = args.iter().rev().find(|a| a.starts_with("--")).unwrap();
        refused(&out, &[option]);
    }
    std::fs::remove_dir_all(&runs).ok();
}

#[cfg(unix)]
#[test]
fn endless_inputs_are_refused_at_their_size_limit() {
    let dir = scratch("endless");
    let out = limbs(&["train", "--config", "/dev/zero"]);
    refused(&out, &["/dev/zero", "16 MiB"]);
    let out = limbs(&["eval", "--scenario", "/dev/zero.toml"]);
    assert_ne!(out.status.code(), Some(101));
    let link = dir.join("zero.toml");
    std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
    let out = limbs(&[
        "eval",
        "--scenario",
        link.to_str().unwrap(),
        "--episodes",
        "1",
    ]);
    refused(&out, &["zero.toml", "16 MiB"]);
    let ckpt = dir.join("zero.safetensors");
    std::os::unix::fs::symlink("/dev/zero", &ckpt).unwrap();
    let out = limbs(&["eval", "--model", ckpt.to_str().unwrap(), "--episodes", "1"]);
    refused(&out, &["zero.safetensors", "1 GiB"]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn overwrite_replaces_a_run_but_refuses_a_folder_holding_other_files() {
    let runs = scratch("overwrite");
    let r = runs.to_str().unwrap();
    let out = limbs(&tiny_train(r, "a", &[]));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = runs.join("a");
    let before = listing(&run);
    std::fs::write(run.join("notes.txt"), "mine").unwrap();
    let out = limbs(&tiny_train(r, "a", &["--overwrite"]));
    refused(&out, &["notes.txt", "no run writes"]);
    assert_eq!(
        std::fs::read_to_string(run.join("notes.txt")).unwrap(),
        "mine"
    );
    let mut with_notes = before.clone();
    with_notes.push("notes.txt".into());
    with_notes.sort();
    assert_eq!(listing(&run), with_notes, "nothing removed");
    std::fs::remove_file(run.join("notes.txt")).unwrap();
    let out = limbs(&tiny_train(r, "a", &["--overwrite"]));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(listing(&run), before);
    std::fs::remove_dir_all(&runs).ok();
}

#[test]
fn a_checkpoint_with_a_changed_header_is_refused_by_resume_and_eval() {
    let runs = scratch("header");
    let r = runs.to_str().unwrap();
    let out = limbs(&tiny_train(r, "h", &["--stop-after-updates", "1"]));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ckpt = runs.join("h/checkpoint.safetensors");
    let good = std::fs::read(&ckpt).unwrap();
    let n = u64::from_le_bytes(good[..8].try_into().unwrap()) as usize;
    // The limb count 2 -> 4 in the stored scenario, the method, the checksum's name: edits of
    // the header's text, its length prefix set to match.
    let edits = [
        ("\\\"num_limbs\\\":2", "\\\"num_limbs\\\":4"),
        (
            "\\\"method\\\":\\\"dgn\\\"",
            "\\\"method\\\":\\\"dgn-nomsg\\\"",
        ),
        ("\\\"checksum\\\":", "\\\"checksumx\\\":"),
    ];
    for (from, to) in edits {
        let header = String::from_utf8(good[8..8 + n].to_vec()).unwrap();
        assert!(header.contains(from), "{from} not in the header");
        let header = header.replacen(from, to, 1);
        let mut bytes = (header.len() as u64).to_le_bytes().to_vec();
        bytes.extend_from_slice(header.as_bytes());
        bytes.extend_from_slice(&good[8 + n..]);
        std::fs::write(&ckpt, &bytes).unwrap();
        let out = limbs(&[
            "train",
            "--resume",
            runs.join("h").to_str().unwrap(),
            "--quiet",
        ]);
        refused(&out, &["checkpoint.safetensors"]);
        let out = limbs(&[
            "eval",
            "--model",
            ckpt.to_str().unwrap(),
            "--episodes",
            "1",
            "--steps",
            "5",
        ]);
        refused(&out, &["checkpoint.safetensors"]);
    }
    std::fs::write(&ckpt, &good).unwrap();
    let out = limbs(&[
        "train",
        "--resume",
        runs.join("h").to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::remove_dir_all(&runs).ok();
}

/// Runs `limbs` with a file-size limit of `limit` bytes (SIGXFSZ ignored, so a write past
/// it fails with EFBIG, as one on a full disk fails with ENOSPC).
#[cfg(unix)]
fn limbs_on_a_small_disk(args: &[&str], limit: u64) -> Output {
    use std::os::unix::process::CommandExt;
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_limbs"));
    cmd.args(args);
    // SAFETY: between fork and exec only async-signal-safe calls (signal, setrlimit).
    unsafe {
        cmd.pre_exec(move || {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            let lim = libc::rlimit {
                rlim_cur: limit as libc::rlim_t,
                rlim_max: limit as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.output().expect("run limbs")
}

#[cfg(unix)]
#[test]
fn outputs_that_fail_to_write_leave_the_good_file_in_place() {
    let dir = scratch("fulldisk");
    let d = |n: &str| dir.join(n).to_str().unwrap().to_string();
    let ep = d("ep.json");
    let out = limbs(&[
        "record", "--policy", "random", "--steps", "60", "--out", &ep,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cases: Vec<(String, Vec<String>)> = vec![
        (
            d("big.json"),
            vec![
                "record".into(),
                "--steps".into(),
                "300".into(),
                "--out".into(),
                d("big.json"),
            ],
        ),
        (
            d("big.json.gz"),
            vec![
                "record".into(),
                "--steps".into(),
                "300".into(),
                "--out".into(),
                d("big.json.gz"),
            ],
        ),
        (
            d("page.html"),
            vec!["replay".into(), ep.clone(), "--out".into(), d("page.html")],
        ),
        (
            d("ep.gif"),
            vec![
                "render".into(),
                ep.clone(),
                "--out".into(),
                d("ep.gif"),
                "--width".into(),
                "64".into(),
                "--height".into(),
                "48".into(),
            ],
        ),
        (
            d("ep.png"),
            vec![
                "render".into(),
                ep.clone(),
                "--out".into(),
                d("ep.png"),
                "--width".into(),
                "256".into(),
                "--height".into(),
                "256".into(),
            ],
        ),
        (
            d("eval.json"),
            vec![
                "eval".into(),
                "--policy".into(),
                "random".into(),
                "--episodes".into(),
                "3".into(),
                "--steps".into(),
                "5".into(),
                "--out".into(),
                d("eval.json"),
            ],
        ),
    ];
    for (target, args) in cases {
        std::fs::write(&target, "GOOD").unwrap();
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = limbs_on_a_small_disk(&args, 100);
        refused(&out, &[]);
        assert_eq!(
            std::fs::read_to_string(&target).unwrap(),
            "GOOD",
            "{args:?} damaged {target}"
        );
        // With room, the same command replaces the file and leaves no temporary.
        let out = limbs(&args);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert_ne!(std::fs::read(&target).unwrap(), b"GOOD");
        assert!(
            listing(&dir).iter().all(|n| !n.starts_with(".tmp-")),
            "{args:?} left {:?}",
            listing(&dir)
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn multi_member_gzip_recordings_are_read_whole() {
    let dir = scratch("gzip");
    let gz = dir.join("ep.json.gz");
    let out = limbs(&[
        "record",
        "--policy",
        "random",
        "--steps",
        "20",
        "--out",
        gz.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The same document split over two gzip members (`cat a.gz b.gz`).
    let json = {
        use std::io::Read;
        let mut s = Vec::new();
        flate2::read::GzDecoder::new(std::fs::File::open(&gz).unwrap())
            .read_to_end(&mut s)
            .unwrap();
        s
    };
    let member = |b: &[u8]| {
        use std::io::Write;
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        e.write_all(b).unwrap();
        e.finish().unwrap()
    };
    let half = json.len() / 2;
    let mut two = member(&json[..half]);
    two.extend(member(&json[half..]));
    let multi = dir.join("multi.json.gz");
    std::fs::write(&multi, two).unwrap();
    let page = dir.join("multi.html");
    let out = limbs(&[
        "replay",
        multi.to_str().unwrap(),
        "--out",
        page.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let page_one = dir.join("one.html");
    let out = limbs(&[
        "replay",
        gz.to_str().unwrap(),
        "--out",
        page_one.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    assert_eq!(
        std::fs::read(&page).unwrap(),
        std::fs::read(&page_one).unwrap()
    );
    std::fs::remove_dir_all(&dir).ok();
}

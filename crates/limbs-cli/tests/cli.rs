//! End-to-end tests of the `limbs` binary.

use std::process::Command;

/// The comma-separated fields of one line of the CLI's CSV outputs (none quote commas).
fn csv_fields(line: &str) -> Vec<&str> {
    line.split(',').collect()
}

fn limbs(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_limbs"))
        .args(args)
        .output()
        .expect("run limbs")
}

/// The shipped stand-up DGN evaluates zero-shot with 12 limbs, tested from
/// apart (its `eval.overrides`), not with its training curriculum, and says so.
#[test]
fn shipped_standup_dgn_evaluates_on_twelve_limbs_from_apart() {
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/standup/dgn/seed0"
    );
    let out = limbs(&[
        "eval",
        "--model",
        model,
        "--scenario",
        "standup-more",
        "--episodes",
        "2",
        "--steps",
        "50",
    ]);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stderr}");
    assert!(
        stdout.contains("on standup-more (2 episodes x 50 steps)"),
        "{stdout}"
    );
    assert!(
        stderr.contains("then its evaluations' overrides episode.start_as_chain=0"),
        "{stderr}"
    );
}

#[test]
fn scenarios_lists_every_table_row() {
    let out = limbs(&["scenarios"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for name in [
        "standup",
        "standup-more",
        "standup-fewer",
        "standup-water-more",
        "standup-winds",
        "standup-strong-winds",
        "standup-wind",
        "standup-wind-more",
        "standup-wind-strong",
        "standup-wind-water-more-strong",
        "locomotion",
        "locomotion-more",
        "locomotion-fewer",
        "locomotion-water-more",
        "locomotion-hurdles",
        "locomotion-gaps",
        "locomotion-bimodal",
        "locomotion-stairs",
        "locomotion-valley",
    ] {
        assert!(
            text.lines().any(|l| l.starts_with(&format!("{name} "))),
            "{name} missing"
        );
    }
}

#[test]
fn recording_reads_from_python_with_the_standard_library() {
    let dir = std::env::temp_dir().join(format!("limbs-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("ep.json.gz");
    let p = path.to_str().unwrap();
    let out = limbs(&[
        "record",
        "--scenario",
        "standup",
        "--policy",
        "random",
        "--seed",
        "3",
        "--steps",
        "50",
        "--out",
        p,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let script = r#"
import gzip, json, sys
d = json.load(gzip.open(sys.argv[1]))
assert d["format"] == "limbs-episode" and d["version"] == 1
assert len(d["frames"]) == 51 and len(d["frames"][0]["limbs"]) == 6
t = d["terrain"]
assert len(t["heights"]) == t["tiles_x"] * t["tiles_y"]
l = d["frames"][-1]["limbs"][0]
assert len(l["position"]) == 3 and len(l["orientation"]) == 4 and l["touch"][0] in ("floor", "limb", "nothing")
score = sum(sum(x["reward"] for x in f["limbs"]) / 6 for f in d["frames"][1:])
assert abs(score - d["summary"]["stats"]["score"]) < 1e-3 * max(1, abs(score)), (score, d["summary"])
print("ok", len(d["frames"]))
"#;
    let py = Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(p)
        .output()
        .expect("python3");
    assert!(
        py.status.success(),
        "{}",
        String::from_utf8_lossy(&py.stderr)
    );
    assert!(String::from_utf8_lossy(&py.stdout).starts_with("ok 51"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn scripted_chain_evaluation_reports_its_score() {
    let out = limbs(&[
        "eval",
        "--policy",
        "scripted",
        "--scenario",
        "standup",
        "--set",
        "episode.morphology=chain",
        "--episodes",
        "1",
        "--steps",
        "1200",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(summary_number(&text, "normalised ") > 4.0, "{text}");
}

/// The number after `key` in a `limbs eval` summary line.
fn summary_number(text: &str, key: &str) -> f64 {
    text.split(key)
        .nth(1)
        .and_then(|s| s.split(|c: char| c.is_whitespace() || c == ',').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("`{key}` and a number in: {text}"))
}

#[test]
fn eval_tests_a_fixed_body_model_on_the_body_it_was_trained_on() {
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/locomotion/monolithic-fixed/seed0"
    );
    let eval = |extra: &[&str]| {
        let mut args = vec![
            "eval",
            "--model",
            model,
            "--scenario",
            "locomotion",
            "--deterministic",
            "--episodes",
            "2",
            "--steps",
            "100",
        ];
        args.extend_from_slice(extra);
        let out = limbs(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        (
            String::from_utf8(out.stdout).unwrap(),
            String::from_utf8(out.stderr).unwrap(),
        )
    };
    // The run's method has a fixed chain: the six limbs stay one assembly.
    let (text, err) = eval(&[]);
    assert!(
        err.contains("monolithic-fixed body (a fixed chain)"),
        "{err}"
    );
    assert_eq!(summary_number(&text, "mean assembly size "), 6.0, "{text}");
    // A --set of the same key comes after the training overrides and wins.
    let (text, _) = eval(&["--set", "episode.morphology=dynamic"]);
    assert!(summary_number(&text, "mean assembly size ") < 6.0, "{text}");
    // Without --scenario a model is tested where it was trained (here locomotion, whose
    // score is a distance), not on the hand-written policies' default, standup.
    let out = limbs(&["eval", "--model", model, "--episodes", "1", "--steps", "50"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains(") on locomotion ("),
        "{text}"
    );
}

#[test]
fn bad_input_is_a_message_not_a_panic() {
    let out = limbs(&["eval", "--scenario", "moonwalk"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.starts_with("error: unknown scenario `moonwalk`"),
        "{err}"
    );
    let out = limbs(&["eval", "--set", "episode.num_limbs=0"]);
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("episode.num_limbs") && err.contains("1..=256"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
}

/// `limbs record --deterministic` records the episode `limbs eval --deterministic --record`
/// records (mean actions), and not the sampled one.
#[test]
fn record_deterministic_acts_as_eval_deterministic() {
    let dir = std::env::temp_dir().join(format!("limbs-cli-det-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/standup/dgn/seed0"
    );
    // The recording goes to `--out` for `record`, to `--record` for `eval`.
    let frames = |args: &[&str], name: &str| -> serde_json::Value {
        let path = dir.join(name);
        let mut a = args.to_vec();
        let flag = if a[0] == "eval" { "--record" } else { "--out" };
        a.extend([flag, path.to_str().unwrap()]);
        let o = limbs(&a);
        assert!(
            o.status.success(),
            "{a:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let d: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        d["frames"].clone()
    };
    let common = ["--model", model, "--steps", "30", "--seed", "3"];
    let mut rec = vec!["record", "--deterministic"];
    rec.extend(common);
    let mut ev = vec!["eval", "--deterministic", "--episodes", "1"];
    ev.extend(common);
    let mut sampled = vec!["record"];
    sampled.extend(common);
    let det = frames(&rec, "rec.json");
    assert_eq!(det, frames(&ev, "eval.json"));
    assert_ne!(det, frames(&sampled, "sampled.json"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn record_replay_and_render_produce_viewable_files() {
    let dir = std::env::temp_dir().join(format!("limbs-cli-view-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ep = dir.join("ep.json.gz");
    let html = dir.join("direct.html");
    let out = limbs(&[
        "record",
        "--scenario",
        "locomotion-water-more",
        "--policy",
        "random",
        "--steps",
        "20",
        "--out",
        ep.to_str().unwrap(),
        "--html",
        html.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.contains("\"scenario\":\"locomotion-water-more\""));
    assert!(page.contains("\"water\":true"));
    assert!(page.contains("\"limbs\":12"));

    let replay = dir.join("replay.html");
    let out = limbs(&[
        "replay",
        ep.to_str().unwrap(),
        "--out",
        replay.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(&replay).unwrap(),
        page,
        "same episode, same page"
    );

    let gif = dir.join("ep.gif");
    let out = limbs(&[
        "render",
        ep.to_str().unwrap(),
        "--out",
        gif.to_str().unwrap(),
        "--width",
        "64",
        "--height",
        "48",
        "--every",
        "5",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&gif).unwrap();
    assert!(bytes.starts_with(b"GIF89a"));
    assert!(String::from_utf8_lossy(&out.stdout).contains("rendered 5 frame(s)"));

    let bad = limbs(&[
        "render",
        ep.to_str().unwrap(),
        "--out",
        gif.to_str().unwrap(),
        "--width",
        "1",
    ]);
    assert!(!bad.status.success());
    let msg = String::from_utf8_lossy(&bad.stderr);
    assert!(
        msg.contains("--width") && msg.contains("16..=4096"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn plot_draws_the_shipped_models_training_curves() {
    let dir = std::env::temp_dir().join(format!("limbs-cli-plot-{}", std::process::id()));
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models");
    let out = limbs(&["plot", "--models", models, "--out", dir.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("standup / dgn"), "{text}");
    let png = std::fs::read(dir.join("training-curves.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
    let csv = std::fs::read_to_string(dir.join("training-curves.csv")).unwrap();
    // task,method,seeds,...: the stand-up DGN's curve, over however many seeds are shipped.
    assert!(
        csv.lines()
            .map(csv_fields)
            .any(|f| f[..2] == ["standup", "dgn"] && f[2].parse::<usize>().is_ok_and(|n| n >= 1)),
        "{csv}"
    );
    // The appendix's variant of Figure 4 adds DGN on the fixed chain, which the main
    // figure leaves out.
    assert!(
        csv.lines()
            .map(csv_fields)
            .any(|f| f[..2] == ["locomotion", "dgn-static"]),
        "{csv}"
    );
    let main = std::fs::read_to_string(dir.join("training-curves.svg")).unwrap();
    let variant = std::fs::read_to_string(dir.join("training-curves-static.svg")).unwrap();
    assert!(!main.contains("dgn-static") && variant.contains("dgn-static"));
    assert!(text.contains("training-curves-static.png"), "{text}");
    // The appendix's chains of 1..=6 limbs, every point at the same budget.
    let counts = std::fs::read_to_string(dir.join("limb-count.csv")).unwrap();
    for task in ["standup", "locomotion"] {
        let rows: Vec<&str> = counts
            .lines()
            .filter(|l| l.starts_with(&format!("{task},")))
            .collect();
        assert_eq!(rows.len(), 6, "{counts}");
        let budgets: std::collections::BTreeSet<&str> =
            rows.iter().map(|l| l.split(',').nth(3).unwrap()).collect();
        assert_eq!(budgets.len(), 1, "{counts}");
    }
    // The morphology over training: per bin, the fractions of limbs sum to one.
    let sizes = std::fs::read_to_string(dir.join("assembly-sizes-training.csv")).unwrap();
    let mut per_bin: std::collections::BTreeMap<(String, String, String), f64> = Default::default();
    for l in sizes.lines().skip(1) {
        let f = csv_fields(l);
        *per_bin
            .entry((f[0].into(), f[1].into(), f[3].into()))
            .or_default() += f[5].parse::<f64>().unwrap();
    }
    assert!(!per_bin.is_empty());
    for (k, total) in per_bin {
        assert!((total - 1.0).abs() < 1e-6, "{k:?}: {total}");
    }
    assert!(dir.join("assembly-sizes-training.png").exists());
    assert!(dir.join("limb-count.svg").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn suite_writes_both_tables_deterministically() {
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models");
    let base = std::env::temp_dir().join(format!("limbs-cli-suite-{}", std::process::id()));
    let run = |name: &str| {
        let out = base.join(name);
        let o = limbs(&[
            "suite",
            "--models",
            models,
            "--out",
            out.to_str().unwrap(),
            "--episodes",
            "2",
            "--steps",
            "30",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
        (
            read("table1.md"),
            read("table2.md"),
            read("results.csv"),
            read("limb-sweep.csv"),
            read("assembly-sizes-test.csv"),
            read("tables.csv"),
        )
    };
    let a = run("a");
    let b = run("b");
    assert_eq!(a.2, b.2, "same models, same seeds, same results");
    assert_eq!(a.5, b.5, "the tables' cells as CSV too");
    // A cell over several seeds: the mean and std over seeds of the per-seed means.
    let per_seed: Vec<f64> =
        a.2.lines()
            .filter(|l| l.starts_with("locomotion,dgn,seed") && l.contains(",locomotion,"))
            .map(|l| l.split(',').nth(4).unwrap().parse().unwrap())
            .collect();
    assert!(per_seed.len() >= 2, "{}", a.2);
    let cell: Vec<&str> =
        a.5.lines()
            .find(|l| l.starts_with("table1,locomotion,dgn,locomotion,training,"))
            .unwrap_or_else(|| panic!("{}", a.5))
            .split(',')
            .collect();
    let k = per_seed.len() as f64;
    let mean = per_seed.iter().sum::<f64>() / k;
    let std = (per_seed.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / k).sqrt();
    assert_eq!(cell[5], per_seed.len().to_string());
    assert!(
        (cell[6].parse::<f64>().unwrap() - mean).abs() < 1e-9,
        "{cell:?}"
    );
    assert!(
        (cell[7].parse::<f64>().unwrap() - std).abs() < 1e-9,
        "{cell:?}"
    );
    assert!(cell[8].parse::<f64>().unwrap() > 0.0, "{cell:?}");
    assert_eq!(a.3, b.3, "the limb sweep too");
    assert_eq!(a.4, b.4, "and the morphology at test");
    // The DGN trained on 6 limbs is swept over 1..=12 limbs.
    // limb-sweep.csv: task,method,seeds,limbs,...
    for k in [1, 6, 12] {
        assert!(
            a.3.lines()
                .map(csv_fields)
                .any(|f| f[..2] == ["standup", "dgn"] && f[3] == k.to_string()),
            "{}",
            a.3
        );
    }
    // Fractions of limb-steps by assembly size sum to one per model.
    let total: f64 =
        a.4.lines()
            .filter(|l| l.starts_with("standup,dgn,"))
            .map(|l| l.split(',').nth(4).unwrap().parse::<f64>().unwrap())
            .sum();
    assert!((total - 1.0).abs() < 1e-9, "{total}");
    // The tables differ only in the --out path quoted in their header line.
    let body = |t: &str| t.lines().skip(3).collect::<Vec<_>>().join("\n");
    assert_eq!(body(&a.0), body(&b.0));
    assert_eq!(body(&a.1), body(&b.1));
    assert!(a.0.contains("| Standing Up (training: `standup`) |"));
    // Beside our cells, each row carries the paper's raw scores (Table 1, stand-up).
    assert!(a.0.contains("| 17518 · 4104 · 5351 |"), "{}", a.0);
    assert!(a
        .1
        .contains("Strong Winds (zero-shot: `standup-strong-winds`)"));
    // A monolithic policy cannot take 12 limbs.
    assert!(
        a.2.lines()
            .any(|l| l.starts_with("standup,monolithic-dynamic,seed0,standup-more,,")),
        "{}",
        a.2
    );
    std::fs::remove_dir_all(&base).ok();
}

/// Every file of `dir`, by name, with its bytes.
fn files_of(dir: &std::path::Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect()
}

/// The suite in shards (`--plan`, then `--only ... --cells-out`, then `--from-cells`), as
/// `python -m limbs.cluster suite` runs it, writes the same bytes as one `limbs suite`.
/// `limbs suite` over `models` into `out` with 2 episodes of 20 steps per pair, the limb sweep
/// up to `limb_sweep`, and `extra`: its output and its arguments.
fn tiny_suite(
    models: &std::path::Path,
    out: &std::path::Path,
    limb_sweep: &str,
    extra: &[&str],
) -> (std::process::Output, Vec<String>) {
    let mut a = vec![
        "suite",
        "--models",
        models.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--episodes",
        "2",
        "--steps",
        "20",
        "--limb-sweep",
        limb_sweep,
    ];
    a.extend_from_slice(extra);
    (limbs(&a), a.into_iter().map(String::from).collect())
}

#[test]
fn suite_in_shards_writes_the_same_files_as_one_run() {
    let base = std::env::temp_dir().join(format!("limbs-cli-shards-{}", std::process::id()));
    let models = base.join("models");
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models");
    for run in ["standup/dgn/seed0", "standup/monolithic-dynamic/seed0"] {
        let dir = models.join(run);
        std::fs::create_dir_all(&dir).unwrap();
        for f in ["config.toml", "final.safetensors"] {
            std::fs::copy(format!("{shipped}/{run}/{f}"), dir.join(f)).unwrap();
        }
    }
    let out = base.join("results");
    let common = |extra: &[&str]| {
        let (o, a) = tiny_suite(&models, &out, "2", extra);
        assert!(
            o.status.success(),
            "{a:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8(o.stdout).unwrap()
    };
    common(&[]);
    let whole = files_of(&out);
    std::fs::remove_dir_all(&out).unwrap();

    let plan: serde_json::Value = serde_json::from_str(&common(&["--plan"])).unwrap();
    let keys: Vec<&str> = plan["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["key"].as_str().unwrap())
        .collect();
    // standup, standup-more, standup-fewer and the other three rows of standup's sections,
    // for both models, plus the DGN's sweep over 1 and 2 limbs.
    assert!(keys.contains(&"standup/dgn/seed0/standup@2"), "{keys:?}");
    assert!(keys.contains(&"standup/monolithic-dynamic/seed0/standup-more"));
    let cells = base.join("cells");
    let cells_arg = cells.to_str().unwrap();
    for shard in keys.chunks(keys.len().div_ceil(3)) {
        let mut a = vec!["--cells-out", cells_arg];
        for k in shard {
            a.extend(["--only", k]);
        }
        common(&a);
    }
    common(&["--from-cells", cells_arg]);
    let merged = files_of(&out);
    assert_eq!(
        whole.keys().collect::<Vec<_>>(),
        merged.keys().collect::<Vec<_>>()
    );
    for (name, bytes) in &whole {
        assert!(&merged[name] == bytes, "{name} differs");
    }
    // A merge with other options than its shards' (here the evaluation seed, or a --set) is
    // refused, naming a cell file, instead of writing tables that mix the two.
    for other in [&["--seed", "7"][..], &["--set", "world.friction=0.05"]] {
        let (o, _) = tiny_suite(
            &models,
            &base.join("mixed"),
            "2",
            &[&["--from-cells", cells_arg][..], other].concat(),
        );
        let text = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && text.contains("this merge asks for") && text.contains(".json"),
            "{other:?}: {text}"
        );
    }
    // A shard naming a pair the plan lacks, and a merge missing a cell, are errors.
    let bad = limbs(&[
        "suite",
        "--models",
        models.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--only",
        "standup/dgn/seed9/standup",
        "--cells-out",
        cells_arg,
    ]);
    let text = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && text.contains("standup/dgn/seed9/standup"),
        "{text}"
    );
    std::fs::remove_file(cells.join("standup+dgn+seed0+standup@2.json")).unwrap();
    let missing = limbs(&[
        "suite",
        "--models",
        models.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--episodes",
        "2",
        "--steps",
        "20",
        "--limb-sweep",
        "2",
        "--from-cells",
        cells_arg,
    ]);
    let text = String::from_utf8_lossy(&missing.stderr);
    assert!(
        !missing.status.success() && text.contains("standup/dgn/seed0/standup@2"),
        "{text}"
    );

    // `--weights best` evaluates best.safetensors: the DGN's cells equal those of a tree whose
    // final.safetensors is that file; a folder without one is skipped with a note.
    std::fs::copy(
        format!("{shipped}/standup/dgn/seed1/final.safetensors"),
        models.join("standup/dgn/seed0/best.safetensors"),
    )
    .unwrap();
    let swapped = base.join("swapped");
    std::fs::create_dir_all(swapped.join("standup/dgn/seed0")).unwrap();
    for (from, to) in [
        ("config.toml", "config.toml"),
        ("best.safetensors", "final.safetensors"),
    ] {
        std::fs::copy(
            models.join("standup/dgn/seed0").join(from),
            swapped.join("standup/dgn/seed0").join(to),
        )
        .unwrap();
    }
    // (DGN rows of results.csv, table1.md + limb-sweep.md, stderr.)
    let dgn_rows = |tree: &std::path::Path, extra: &[&str]| -> (Vec<String>, String, String) {
        let out = base.join("weights-out");
        std::fs::remove_dir_all(&out).ok();
        let (o, _) = tiny_suite(tree, &out, "1", extra);
        let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
        let sweep = std::fs::read_to_string(out.join("limb-sweep.md")).unwrap();
        let rows = csv
            .lines()
            .filter(|l| l.starts_with("standup,dgn,"))
            .map(String::from)
            .collect();
        let table = std::fs::read_to_string(out.join("table1.md")).unwrap() + &sweep;
        (rows, table, String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let (best, table, stderr) = dgn_rows(&models, &["--weights", "best"]);
    let (as_final, _, _) = dgn_rows(&swapped, &[]);
    let (final_rows, plain_table, _) = dgn_rows(&models, &[]);
    assert!(!best.is_empty());
    assert_eq!(
        best, as_final,
        "--weights best did not evaluate best.safetensors"
    );
    assert_ne!(best, final_rows);
    // Both table1.md and limb-sweep.md say which weights.
    assert_eq!(table.matches("`best.safetensors`").count(), 2, "{table}");
    assert!(!plain_table.contains("best.safetensors"));
    assert!(
        stderr.contains("no best.safetensors"),
        "the monolithic folder has none: {stderr}"
    );

    // `--set` changes every test scenario (the cells, and both headers say so) and is the
    // same as the override in a scenario of one's own; one that does not apply is refused
    // before anything is evaluated, naming the option.
    let (icy, icy_table, _) = dgn_rows(&models, &["--set", "world.friction=0.05"]);
    assert_ne!(icy, final_rows, "--set world.friction changed nothing");
    assert_eq!(
        icy_table
            .matches("(`--set`): `world.friction=0.05`")
            .count(),
        2,
        "{icy_table}"
    );
    assert!(!plain_table.contains("--set"));
    let one_cell = |extra: &[&str]| {
        let o = limbs(
            &[
                &[
                    "eval",
                    "--model",
                    models.join("standup/dgn/seed0").to_str().unwrap(),
                    "--scenario",
                    "standup",
                    "--episodes",
                    "2",
                    "--steps",
                    "20",
                    "--seed",
                    "1000",
                    "--deterministic",
                ],
                extra,
            ]
            .concat(),
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        let normalised = text
            .split("normalised ")
            .nth(1)
            .unwrap_or_else(|| panic!("{text}"));
        normalised.split(' ').next().unwrap().to_string()
    };
    let icy_training = icy
        .iter()
        .find(|l| l.starts_with("standup,dgn,seed0,standup,"))
        .unwrap();
    let mean: f64 = icy_training.split(',').nth(4).unwrap().parse().unwrap();
    assert_eq!(
        format!("{mean:.3}"),
        one_cell(&["--set", "world.friction=0.05"]),
        "{icy_training}"
    );
    let (o, _) = tiny_suite(
        &models,
        &base.join("refused"),
        "1",
        &["--set", "limb.max_torque=-1"],
    );
    let text = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && text.contains("--set") && text.contains("limb.max_torque"),
        "{text}"
    );
    assert!(!base.join("refused/results.csv").exists());
    std::fs::remove_dir_all(&base).ok();
}

/// The reliability probes (`scripts/reliability-probes.sh`: run folders used twice or at once,
/// edited configs, divergence, lost final models, corrupt or foreign checkpoints, broken
/// recordings, bad cameras, empty or oversized inputs, a closed pipe) against this build:
/// every one ends in a clear error or the correct behaviour, none panics.
#[test]
fn reliability_probes_end_in_errors_or_the_right_behaviour() {
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scripts/reliability-probes.sh"
    );
    let out = Command::new("bash")
        .arg(script)
        .arg(env!("CARGO_BIN_EXE_limbs"))
        .output()
        .expect("run the probes");
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{report}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        report.lines().filter(|l| l.contains(" rc=")).count() >= 28,
        "{report}"
    );
}

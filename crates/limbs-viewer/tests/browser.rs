//! The replay page in a real browser: headless Chromium (Debian's `chromium`) driven by
//! Playwright's core (`web/node_modules`, `npm ci` in `web/`) through `web/test/browser.mjs`,
//! which seeks to a frame, screenshots the canvas and checks that each limb is drawn, in its
//! assembly's colour, at the pixel where the recording's position projects.
//!
//! `.ci/run` installs both and sets `LIMBS_BROWSER_TESTS=1`, which makes a missing browser a
//! failure; elsewhere the test says it was skipped and why.

use std::path::Path;
use std::process::Command;

use limbs_sim::record::Recording;
use limbs_viewer::{replay_html, ReplayData};

#[test]
fn replay_page_draws_limbs_where_the_recording_puts_them() {
    let web = Path::new(env!("CARGO_MANIFEST_DIR")).join("web");
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    let required = std::env::var_os("LIMBS_BROWSER_TESTS").is_some();
    let node_ok = Command::new("node")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    let missing: Vec<&str> = [
        (!node_ok).then_some("node"),
        (!Path::new(&chromium).exists()).then_some("chromium (apt install chromium)"),
        (!web.join("node_modules/playwright-core").exists())
            .then_some("playwright-core (npm ci in crates/limbs-viewer/web)"),
    ]
    .into_iter()
    .flatten()
    .collect();
    if !missing.is_empty() {
        assert!(
            !required,
            "LIMBS_BROWSER_TESTS is set but {} missing",
            missing.join(", ")
        );
        eprintln!(
            "SKIPPED browser test: {} missing (set LIMBS_BROWSER_TESTS=1 to require it)",
            missing.join(", ")
        );
        return;
    }
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/tiny.json");
    let rec = Recording::load(fixture.to_str().unwrap()).unwrap();
    let page = replay_html(&ReplayData::from_recording(&rec).unwrap()).unwrap();
    let dir = std::env::temp_dir().join(format!("limbs-browser-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let html = dir.join("tiny.html");
    std::fs::write(&html, page).unwrap();
    let out = Command::new("node")
        .current_dir(&web)
        .arg("test/browser.mjs")
        .arg(&html)
        .arg(dir.join("screenshot.png"))
        .env("CHROMIUM", &chromium)
        .output()
        .expect("node runs");
    let log = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "browser check failed:\n{log}");
    assert!(log.contains("browser check passed"), "{log}");
    assert!(
        log.matches(": ok").count() >= 3,
        "every limb checked:\n{log}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

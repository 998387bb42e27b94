//! Fuzzes the recording reader: the viewer's fixture episode, edited as JSON (leaves,
//! arrays, keys) or as text. An accepted recording goes through everything that reads one:
//! the replay data, the replay page and the software renderer (first and last frame).

use std::sync::OnceLock;

use limbs_fuzz::{
    apply_json, apply_text, fuzz, json_edits, text_edits, JsonEdit, Outcome, TextEdit,
};
use limbs_sim::record::Recording;
use limbs_viewer::render::Renderer;
use limbs_viewer::{replay_html, CameraMode, RenderOptions, ReplayData};
use proptest::prelude::*;
use serde_json::Value;

fn fixture() -> &'static (String, Value) {
    static S: OnceLock<(String, Value)> = OnceLock::new();
    S.get_or_init(|| {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../limbs-viewer/tests/fixtures/tiny.json"
        );
        let text = std::fs::read_to_string(path).unwrap();
        let doc = serde_json::from_str(&text).unwrap();
        (text, doc)
    })
}

/// What runs on an accepted recording.
fn exercise(rec: &Recording) {
    let Ok(data) = ReplayData::from_recording(rec) else {
        return;
    };
    let _ = replay_html(&data);
    for camera in [
        CameraMode::Follow {
            offset: [-6.0, -6.5, 4.5],
        },
        CameraMode::Fixed {
            eye: [0.0, 0.0, 10.0],
            target: [0.0, 0.0, 0.0],
        },
    ] {
        let opts = RenderOptions {
            width: 16,
            height: 16,
            supersample: 1,
            camera,
            ..RenderOptions::default()
        };
        if let Ok(mut r) = Renderer::new(&data, opts) {
            r.frame(0);
            r.frame(data.frames - 1);
        }
    }
}

#[derive(Debug, Clone)]
enum Edits {
    Json(Vec<JsonEdit>),
    Text(Vec<TextEdit>),
}

#[test]
fn recordings_never_panic() {
    let strategy = prop_oneof![
        3 => json_edits().prop_map(Edits::Json),
        1 => text_edits().prop_map(Edits::Text),
    ];
    fuzz("recordings", strategy, |edits| {
        let (text, doc) = fixture();
        let bytes = match &edits {
            Edits::Json(e) => {
                let mut d = doc.clone();
                apply_json(&mut d, e);
                serde_json::to_vec(&d).unwrap()
            }
            Edits::Text(e) => apply_text(text.as_bytes(), e),
        };
        match Recording::from_json(&bytes, "fuzz.json") {
            Ok(rec) => {
                exercise(&rec);
                Outcome::Accepted
            }
            Err(_) => Outcome::Rejected,
        }
    });
}

/// The fixture itself is accepted, and a terrain shorter than its grid is refused (it used
/// to panic in the renderer and give a broken replay page).
#[test]
fn the_fixture_reads_and_short_heights_are_refused() {
    let (text, doc) = fixture();
    exercise(&Recording::from_json(text.as_bytes(), "tiny.json").unwrap());
    let mut d = doc.clone();
    d["terrain"]["heights"].as_array_mut().unwrap().truncate(3);
    let e = Recording::from_json(&serde_json::to_vec(&d).unwrap(), "short.json").unwrap_err();
    assert!(e.to_string().contains("terrain.heights"), "{e}");
}

//! The software renderer and the replay page on a tiny recorded episode
//! (`tests/fixtures/tiny.json`: 3 limbs, random actions, 40 steps, two of them docking).

use limbs_sim::record::Recording;
use limbs_viewer::render::{Camera, Renderer};
use limbs_viewer::replay::PALETTE;
use limbs_viewer::{
    render_episode, replay_html, CameraMode, RenderOptions, ReplayData, ViewerError,
};

fn fixture() -> ReplayData {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/tiny.json");
    ReplayData::from_recording(&Recording::load(path).expect("fixture loads"))
        .expect("fixture flattens")
}

fn top_down(data: &ReplayData, k: usize) -> RenderOptions {
    let c = data.centroid(k);
    RenderOptions {
        width: 200,
        height: 150,
        supersample: 2,
        start: k,
        end: None,
        every: 1,
        fov_deg: 50.0,
        camera: CameraMode::Fixed {
            eye: [c[0] - 0.3, c[1] - 1.5, c[2] + 7.0],
            target: c,
        },
    }
}

fn hue(c: [u8; 3]) -> (f32, f32) {
    let [r, g, b] = c.map(|v| v as f32);
    let (mx, mn) = (r.max(g).max(b), r.min(g).min(b));
    if mx == mn {
        return (0.0, 0.0);
    }
    let d = mx - mn;
    let h = if mx == r {
        ((g - b) / d).rem_euclid(6.0)
    } else if mx == g {
        (b - r) / d + 2.0
    } else {
        (r - g) / d + 4.0
    };
    (h * 60.0, d / mx)
}

fn same_hue(a: [u8; 3], b: [u8; 3]) -> bool {
    let ((ha, sa), (hb, _)) = (hue(a), hue(b));
    let gap = (ha - hb).abs().min(360.0 - (ha - hb).abs());
    sa > 0.3 && gap < 30.0
}

#[test]
fn limbs_are_drawn_where_the_recording_puts_them_in_their_assembly_colour() {
    let data = fixture();
    for k in [0, 20, 40] {
        let opts = top_down(&data, k);
        let mut r = Renderer::new(&data, opts).unwrap();
        let px = r.frame(k);
        let cam = Camera {
            width: opts.width,
            height: opts.height,
            ..r.camera(k)
        };
        let view = cam.view();
        for i in 0..data.limbs {
            let p = ReplayData::vec3(&data.pos, data.limbs, k, i);
            let want = PALETTE[data.root_of(k, i) % PALETTE.len()];
            let [x, y] = view.project(p).expect("limb in front of the camera");
            let hit = (-1..=1).any(|dy: i32| {
                (-1..=1).any(|dx: i32| {
                    let (xx, yy) = (x as i32 + dx, y as i32 + dy);
                    (0..opts.width as i32).contains(&xx)
                        && (0..opts.height as i32).contains(&yy)
                        && same_hue(px[yy as usize * opts.width + xx as usize], want)
                })
            });
            assert!(
                hit,
                "frame {k}: limb {i} at {p:?} is not drawn at pixel ({x:.0}, {y:.0})"
            );
        }
        // Ground two limb lengths from every limb shows no limb colour.
        let c = data.centroid(k);
        let ground = [c[0] + 2.5, c[1] + 2.5, 0.0];
        let [x, y] = view.project(ground).unwrap();
        let g = px[y as usize * opts.width + x as usize];
        assert!(
            (0..data.limbs).all(|i| !same_hue(g, PALETTE[data.root_of(k, i)])),
            "ground pixel {g:?} has a limb's colour"
        );
    }
    // The fixture really exercises assemblies: in frame 40 limbs 0 and 1 hang on limb 2.
    assert_eq!(data.root_of(40, 0), 2);
    assert_eq!(data.root_of(40, 1), 2);
}

/// Compares against the committed golden image; `LIMBS_BLESS=1` rewrites it.
#[test]
fn golden_frame() {
    let data = fixture();
    let dir = std::env::temp_dir().join(format!("limbs-golden-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("frame.png");
    let mut opts = top_down(&data, 30);
    opts.camera = CameraMode::Follow {
        offset: [-3.0, -3.5, 2.5],
    };
    render_episode(&data, opts, out.to_str().unwrap()).unwrap();
    let golden = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/tiny-frame30.png");
    if std::env::var_os("LIMBS_BLESS").is_some() {
        std::fs::copy(&out, golden).unwrap();
    }
    let (got, want) = (decode(out.to_str().unwrap()), decode(golden));
    assert_eq!(got.len(), want.len(), "image size changed");
    let differing = got
        .iter()
        .zip(&want)
        .filter(|(a, b)| a.abs_diff(**b) > 8)
        .count();
    assert!(
        differing * 1000 <= got.len(),
        "{differing} of {} channel values differ by more than 8 from {golden} (LIMBS_BLESS=1 to accept)",
        got.len()
    );
    std::fs::remove_dir_all(&dir).ok();
}

fn decode(path: &str) -> Vec<u8> {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    buf
}

#[test]
fn gifs_are_deterministic_and_play_in_real_time() {
    let data = fixture();
    let dir = std::env::temp_dir().join(format!("limbs-gif-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let opts = RenderOptions {
        width: 64,
        height: 48,
        every: 4,
        ..Default::default()
    };
    let a = dir.join("a.gif");
    let b = dir.join("b.gif");
    assert_eq!(
        render_episode(&data, opts, a.to_str().unwrap()).unwrap(),
        11
    ); // frames 0, 4, .., 40
    render_episode(&data, opts, b.to_str().unwrap()).unwrap();
    let (ba, bb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(ba, bb);
    let mut dec = gif::DecodeOptions::new();
    dec.set_color_output(gif::ColorOutput::RGBA);
    let mut d = dec.read_info(std::io::Cursor::new(ba)).unwrap();
    let mut n = 0;
    while let Some(f) = d.read_next_frame().unwrap() {
        assert_eq!(f.delay, 8, "4 frames of 20 ms each = 8 cs");
        n += 1;
    }
    assert_eq!(n, 11);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_options_name_the_field() {
    let data = fixture();
    let dir = std::env::temp_dir();
    let out = dir.join("never.gif");
    let out = out.to_str().unwrap();
    for (opts, field) in [
        (
            RenderOptions {
                width: 0,
                ..Default::default()
            },
            "width",
        ),
        (
            RenderOptions {
                every: 0,
                ..Default::default()
            },
            "every",
        ),
        (
            RenderOptions {
                start: 41,
                ..Default::default()
            },
            "start",
        ),
        (
            RenderOptions {
                supersample: 9,
                ..Default::default()
            },
            "supersample",
        ),
        (
            RenderOptions {
                fov_deg: 0.0,
                ..Default::default()
            },
            "fov",
        ),
    ] {
        match render_episode(&data, opts, out) {
            Err(ViewerError::InvalidOption { field: f, .. }) => assert_eq!(f, field),
            other => panic!("expected an error on {field}, got {other:?}"),
        }
    }
    match render_episode(&data, RenderOptions::default(), "x.bmp") {
        Err(ViewerError::InvalidOption { field: "out", .. }) => {}
        other => panic!("expected an error on out, got {other:?}"),
    }
}

#[test]
fn replay_page_embeds_the_episode_and_the_viewer() {
    let data = fixture();
    let page = replay_html(&data).unwrap();
    let start = page
        .find("<script id=\"limbs-replay\" type=\"application/json\">")
        .unwrap();
    let body = &page[start..];
    let json = &body[body.find('>').unwrap() + 1..body.find("</script>").unwrap()];
    let v: serde_json::Value = serde_json::from_str(&json.replace("<\\/", "</")).unwrap();
    assert_eq!(v["frames"], 41);
    assert_eq!(v["limbs"], 3);
    assert_eq!(v["pos"].as_array().unwrap().len(), 41 * 3 * 3);
    assert_eq!(v["parent"][40 * 3], 2); // limb 0 hangs on limb 2 in the last frame
    assert!(page.contains("window.limbsViewer") || page.contains("limbsViewer"));
    assert!(
        page.contains("The MIT License"),
        "three.js licence included"
    );
    assert!(!page.contains("<script src"), "no external scripts");
}

/// With ffmpeg installed an MP4 comes out with one video frame per drawn frame; without it,
/// a clear error that names ffmpeg.
#[test]
fn mp4_through_ffmpeg_or_a_clear_error() {
    let data = fixture();
    let dir = std::env::temp_dir().join(format!("limbs-mp4-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("tiny.mp4");
    let opts = RenderOptions {
        width: 64,
        height: 48,
        every: 2,
        ..Default::default()
    };
    let have_ffmpeg = std::process::Command::new("ffmpeg")
        .arg("-version")
        .output()
        .is_ok();
    match render_episode(&data, opts, out.to_str().unwrap()) {
        Ok(frames) => {
            assert!(have_ffmpeg);
            assert_eq!(frames, 21);
            let bytes = std::fs::read(&out).unwrap();
            assert_eq!(&bytes[4..8], b"ftyp", "an MP4 container");
            if let Ok(probe) = std::process::Command::new("ffprobe")
                .args([
                    "-v",
                    "error",
                    "-count_frames",
                    "-show_entries",
                    "stream=nb_read_frames",
                    "-of",
                    "csv=p=0",
                ])
                .arg(&out)
                .output()
            {
                assert_eq!(String::from_utf8_lossy(&probe.stdout).trim(), "21");
            }
        }
        Err(ViewerError::Encode {
            format: "mp4",
            message,
        }) => {
            assert!(!have_ffmpeg, "ffmpeg is installed but failed: {message}");
            assert!(message.contains("ffmpeg"), "{message}");
        }
        Err(e) => panic!("unexpected error {e}"),
    }
    std::fs::remove_dir_all(&dir).ok();
}

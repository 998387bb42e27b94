//! The episode recording: one JSON document (optionally gzipped) holding the terrain, the
//! limb dimensions and, per step and limb, pose, end positions, parent, touch, action and
//! reward. It is the input of the viewers and of analysis, and reads from Python with
//! `json` (and `gzip`) alone. The format is documented in `docs/recording-format.md`;
//! [`FORMAT_VERSION`] changes whenever a field changes meaning or disappears.

use std::io::{BufRead, Read, Write};

use serde::{Deserialize, Serialize};

use crate::config::{EnvConfig, Task};
use crate::controllers::{check_limb_count, Controller};
use crate::env::{Env, EpisodeStats, LimbAction};
use crate::error::{SimError, SimResult};
use crate::obs::Touch;
use crate::terrain::Terrain;

/// Value of the `format` field.
pub const FORMAT_NAME: &str = "limbs-episode";
/// Version of the format described in `docs/recording-format.md`.
pub const FORMAT_VERSION: u32 = 1;

/// Most frames a recording may hold (an episode of 100,000 steps, 33 minutes at 50 Hz):
/// readers hold a recording in memory whole (about 1 KB per limb and frame).
pub const MAX_FRAMES: usize = 100_000;

/// Largest recording document read, in bytes after decompression (1 GiB).
pub const MAX_RECORDING_BYTES: u64 = 1 << 30;

/// One limb in one frame. Positions in metres, world frame (Z up).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LimbFrame {
    /// Centre of mass.
    pub position: [f32; 3],
    /// Quaternion `[x, y, z, w]`, limb frame to world; the limb axis is local +Z.
    pub orientation: [f32; 4],
    /// Tip of the parent (motor) end.
    pub parent_end: [f32; 3],
    /// Tip of the child (free) end.
    pub child_end: [f32; 3],
    /// Index of the limb whose parent end holds this limb's child end, or null.
    pub parent: Option<usize>,
    /// Whether the magnet is still pulling this limb in (its ball joint not yet locked).
    pub docking: bool,
    /// Touch at the (parent end, child end).
    pub touch: [Touch; 2],
    /// The action taken in the step that led to this frame (zeros in frame 0).
    pub action: LimbAction,
    /// The reward of that step (0 in frame 0).
    pub reward: f32,
    /// Gust force (N, world) acting in that step, or null.
    pub gust: Option<[f32; 3]>,
}

/// The state after one step (frame 0: after the reset).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Steps taken so far.
    pub step: usize,
    /// One entry per limb, in limb order.
    pub limbs: Vec<LimbFrame>,
}

/// Limb dimensions, repeated at the top level for viewers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LimbDims {
    /// Tip-to-tip length (m).
    pub length: f32,
    /// Radius (m).
    pub radius: f32,
}

/// Totals of the recorded episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Episode totals as the environment counted them.
    pub stats: EpisodeStats,
    /// Score in limb lengths (see [`EpisodeStats::normalized_score`]).
    pub normalized_score: f64,
}

/// A whole recorded episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recording {
    /// Always [`FORMAT_NAME`].
    pub format: String,
    /// [`FORMAT_VERSION`] at writing.
    pub version: u32,
    /// Scenario name (or file).
    pub scenario: String,
    /// Name of the policy that acted.
    pub policy: String,
    /// Episode seed.
    pub seed: u64,
    /// Control step (s).
    pub dt: f32,
    /// The task.
    pub task: Task,
    /// Limb dimensions.
    pub limb: LimbDims,
    /// Whether the arena was under water.
    pub water: bool,
    /// Whether gusts blew.
    pub wind: bool,
    /// The resolved config of the environment.
    pub config: EnvConfig,
    /// The ground of the episode.
    pub terrain: Terrain,
    /// Frame 0 is the state after the reset; frame k the state after step k.
    pub frames: Vec<Frame>,
    /// Totals at the end.
    pub summary: Summary,
}

/// Builds a [`Recording`] frame by frame from a running environment.
pub struct Recorder {
    rec: Recording,
}

impl Recorder {
    /// Starts a recording of `env`'s current episode (call right after the reset).
    pub fn new(env: &Env, scenario: &str, policy: &str, seed: u64) -> Self {
        let cfg = env.config();
        let mut r = Self {
            rec: Recording {
                format: FORMAT_NAME.into(),
                version: FORMAT_VERSION,
                scenario: scenario.into(),
                policy: policy.into(),
                seed,
                dt: cfg.world.dt,
                task: cfg.task,
                limb: LimbDims {
                    length: cfg.limb.length,
                    radius: cfg.limb.radius,
                },
                water: cfg.water.enabled,
                wind: cfg.wind.enabled,
                config: cfg.clone(),
                terrain: env.terrain().clone(),
                frames: Vec::new(),
                summary: Summary {
                    stats: EpisodeStats::default(),
                    normalized_score: 0.0,
                },
            },
        };
        let zero = vec![LimbAction::default(); env.num_limbs()];
        r.push(env, &zero);
        r
    }

    /// Appends the frame after a step taken with `actions`.
    pub fn push(&mut self, env: &Env, actions: &[LimbAction]) {
        let g = env.graph();
        let limbs = env
            .limb_states()
            .iter()
            .enumerate()
            .map(|(i, s)| LimbFrame {
                position: s.position,
                orientation: s.orientation,
                parent_end: s.parent_end,
                child_end: s.child_end,
                parent: g.parent(i),
                docking: env.is_docking(i),
                touch: env.touches()[i],
                action: actions[i],
                reward: env.rewards()[i],
                gust: env.gusts()[i].map(|g| g.force),
            })
            .collect();
        self.rec.frames.push(Frame {
            step: env.episode_stats().length,
            limbs,
        });
    }

    /// Closes the recording with the environment's episode totals.
    pub fn finish(mut self, env: &Env) -> Recording {
        let stats = *env.episode_stats();
        let cfg = env.config();
        self.rec.summary = Summary {
            stats,
            normalized_score: stats.normalized_score(cfg.task, cfg.limb.length),
        };
        self.rec
    }
}

/// Records one episode of `env_cfg` (arena seed `seed`) acted by `controller` for at most
/// `steps` steps (the episode's time limit is raised to `steps` where it is lower); `policy`
/// labels the recording; `steps` is at most [`MAX_FRAMES`]` - 1`. The controller's stream starts from [`Controller::reset`]`(seed)`,
/// as in an evaluation. The episode begins as `start` says ([`crate::PaperStart`]: as the
/// paper's do).
pub fn record_episode(
    controller: &mut dyn Controller,
    mut env_cfg: EnvConfig,
    start: std::sync::Arc<dyn crate::EpisodeStart>,
    seed: u64,
    steps: usize,
    scenario: &str,
    policy: &str,
) -> SimResult<Recording> {
    check_limb_count(controller, env_cfg.episode.num_limbs)?;
    if steps >= MAX_FRAMES {
        return Err(SimError::invalid(
            "steps",
            steps,
            &format!(
                "at most {} (a recording holds {MAX_FRAMES} frames)",
                MAX_FRAMES - 1
            ),
        ));
    }
    env_cfg.episode.max_steps = env_cfg.episode.max_steps.max(steps);
    let mut env = Env::with_start(env_cfg, seed, start)?;
    controller.reset(seed);
    let mut rec = Recorder::new(&env, scenario, policy, seed);
    let mut actions = vec![LimbAction::default(); env.num_limbs()];
    for _ in 0..steps {
        controller.act(&env, &mut actions);
        let o = env.step(&actions)?;
        rec.push(&env, &actions);
        if o.terminated || o.truncated {
            break;
        }
    }
    Ok(rec.finish(&env))
}

fn io_err(path: &str, e: impl std::fmt::Display) -> SimError {
    SimError::Io {
        path: path.into(),
        message: e.to_string(),
    }
}

impl Recording {
    /// Writes JSON to `path`, gzipped when the path ends in `.gz`, atomically
    /// ([`crate::files::write_atomic`]: a failed write leaves a file already there intact).
    pub fn save(&self, path: &str) -> SimResult<()> {
        let json = serde_json::to_vec(self).map_err(|e| SimError::Recording(e.to_string()))?;
        crate::files::write_atomic(std::path::Path::new(path), |w| {
            if path.ends_with(".gz") {
                let mut gz = flate2::write::GzEncoder::new(w, flate2::Compression::default());
                gz.write_all(&json)?;
                gz.finish().map(|_| ())
            } else {
                w.write_all(&json)
            }
        })
        .map_err(|e| io_err(path, e))
    }

    /// Reads a recording written by [`Recording::save`] (gzip detected by its magic bytes)
    /// and checks it ([`Recording::check`]). Documents over [`MAX_RECORDING_BYTES`] are
    /// refused before they are read whole.
    pub fn load(path: &str) -> SimResult<Self> {
        let file = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
        let mut reader = std::io::BufReader::new(file);
        let gzipped = reader
            .fill_buf()
            .map_err(|e| io_err(path, e))?
            .starts_with(&[0x1f, 0x8b]);
        let mut json = Vec::new();
        let limit = MAX_RECORDING_BYTES + 1;
        let read = if gzipped {
            // Every member of a multi-member file (`cat a.gz b.gz`), as gzip(1) reads it.
            flate2::read::MultiGzDecoder::new(reader)
                .take(limit)
                .read_to_end(&mut json)
        } else {
            reader.take(limit).read_to_end(&mut json)
        };
        read.map_err(|e| io_err(path, e))?;
        if json.len() as u64 > MAX_RECORDING_BYTES {
            return Err(SimError::Recording(format!(
                "`{path}` holds more than {MAX_RECORDING_BYTES} bytes of JSON; recordings are limited to {MAX_FRAMES} frames"
            )));
        }
        Self::from_json(&json, path)
    }

    /// Parses and checks a recording document (`source` names it in errors).
    pub fn from_json(json: &[u8], source: &str) -> SimResult<Self> {
        let rec: Recording = serde_json::from_slice(json)
            .map_err(|e| SimError::Recording(format!("`{source}`: {e}")))?;
        if rec.format != FORMAT_NAME || rec.version > FORMAT_VERSION {
            return Err(SimError::Recording(format!(
                "`{source}` is {} v{}; this build reads {FORMAT_NAME} up to v{FORMAT_VERSION}",
                rec.format, rec.version
            )));
        }
        rec.check().map_err(|e| {
            let what = match e {
                SimError::InvalidConfig {
                    field,
                    value,
                    expected,
                } => format!("`{field}` = {value}; expected {expected}"),
                other => other.to_string(),
            };
            SimError::Recording(format!("`{source}`: {what}"))
        })?;
        Ok(rec)
    }

    /// Checks what readers rely on: a valid config, a consistent terrain, 1 to
    /// [`MAX_FRAMES`] frames of the same limb count (the config's), parents in range,
    /// finite positive limb dimensions and control step.
    pub fn check(&self) -> SimResult<()> {
        self.config.validate()?;
        self.terrain.check()?;
        let err = |m: String| Err(SimError::Recording(m));
        if self.frames.is_empty() || self.frames.len() > MAX_FRAMES {
            return err(format!(
                "{} frames; a recording holds 1 to {MAX_FRAMES}",
                self.frames.len()
            ));
        }
        let limbs = self.config.episode.num_limbs;
        let d = self.limb;
        if !(d.length.is_finite() && d.length > 0.0 && d.radius.is_finite() && d.radius > 0.0) {
            return err(format!(
                "limb dimensions {} × {} m; expected finite numbers > 0",
                d.length, d.radius
            ));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return err(format!("dt = {}; expected a number > 0 s", self.dt));
        }
        for (k, f) in self.frames.iter().enumerate() {
            if f.limbs.len() != limbs {
                return err(format!(
                    "frame {k} has {} limbs; the config has {limbs}",
                    f.limbs.len()
                ));
            }
            for (i, l) in f.limbs.iter().enumerate() {
                if let Some(p) = l.parent.filter(|&p| p >= limbs || p == i) {
                    return err(format!(
                        "frame {k}, limb {i}: parent {p} is not another limb (0..{limbs})"
                    ));
                }
                let mut numbers = l
                    .position
                    .iter()
                    .chain(&l.orientation)
                    .chain(&l.parent_end)
                    .chain(&l.child_end);
                if numbers.any(|v| !v.is_finite()) {
                    return err(format!("frame {k}, limb {i}: a non-finite pose"));
                }
            }
        }
        Ok(())
    }
}

//! [`ReplayData`]: an episode as flat per-frame arrays, the form the HTML viewer reads
//! (embedded as JSON) and the software renderer draws.

use limbs_sim::record::Recording;
use serde::Serialize;

use crate::error::{ViewerError, ViewerResult};

/// One episode as flat arrays indexed `frame * limbs + limb` (times 3 or 4 components).
#[derive(Debug, Clone, Serialize)]
pub struct ReplayData {
    /// Scenario name.
    pub scenario: String,
    /// Policy name.
    pub policy: String,
    /// Episode seed.
    pub seed: u64,
    /// Control step (s) between frames.
    pub dt: f32,
    /// `"standup"` or `"locomotion"`.
    pub task: String,
    /// Limb length tip to tip and radius (m), as `{length, radius}`.
    pub limb: limbs_sim::record::LimbDims,
    /// Whether the arena is under water.
    pub water: bool,
    /// Whether gusts blow.
    pub wind: bool,
    /// The ground, as in the recording (tile tops, holes, pit floor, edge walls; metres).
    pub terrain: limbs_sim::Terrain,
    /// Number of frames (frame 0: after the reset).
    pub frames: usize,
    /// Number of limbs.
    pub limbs: usize,
    /// Centres of mass (m), 3 per limb and frame.
    pub pos: Vec<f32>,
    /// Orientations `[x, y, z, w]` (limb frame to world; axis = local +Z), 4 per limb and frame.
    pub quat: Vec<f32>,
    /// Parent (motor) end tips (m), 3 per limb and frame.
    pub parent_end: Vec<f32>,
    /// Child (free) end tips (m), 3 per limb and frame.
    pub child_end: Vec<f32>,
    /// Index of the limb holding this limb's child end, −1 for none; 1 per limb and frame.
    pub parent: Vec<i32>,
    /// Gust force (N, world) acting in the step into the frame, zeros for none.
    pub gust: Vec<f32>,
    /// Mean reward over limbs of the step into each frame (0 for frame 0).
    pub reward_mean: Vec<f32>,
    /// Episode score as the environment counted it.
    pub score: f64,
    /// Score in limb lengths.
    pub normalized_score: f64,
}

/// Rounds to 0.1 mm (or 1e-4 of a unit) to keep the embedded JSON small.
fn round4(x: f32) -> f32 {
    (x * 1e4).round() / 1e4
}

impl ReplayData {
    /// Flattens a recording; errors if it has no frames or frames of different limb counts.
    pub fn from_recording(rec: &Recording) -> ViewerResult<Self> {
        let frames = rec.frames.len();
        if frames == 0 {
            return Err(ViewerError::Recording("the recording has no frames".into()));
        }
        let limbs = rec.frames[0].limbs.len();
        let mut out = Self {
            scenario: rec.scenario.clone(),
            policy: rec.policy.clone(),
            seed: rec.seed,
            dt: rec.dt,
            task: format!("{:?}", rec.task).to_lowercase(),
            limb: rec.limb,
            water: rec.water,
            wind: rec.wind,
            terrain: rec.terrain.clone(),
            frames,
            limbs,
            pos: Vec::with_capacity(frames * limbs * 3),
            quat: Vec::with_capacity(frames * limbs * 4),
            parent_end: Vec::with_capacity(frames * limbs * 3),
            child_end: Vec::with_capacity(frames * limbs * 3),
            parent: Vec::with_capacity(frames * limbs),
            gust: Vec::with_capacity(frames * limbs * 3),
            reward_mean: Vec::with_capacity(frames),
            score: rec.summary.stats.score,
            normalized_score: rec.summary.normalized_score,
        };
        for (k, frame) in rec.frames.iter().enumerate() {
            if frame.limbs.len() != limbs {
                return Err(ViewerError::Recording(format!(
                    "frame {k} has {} limbs, frame 0 has {limbs}",
                    frame.limbs.len()
                )));
            }
            let mut reward = 0.0f64;
            for l in &frame.limbs {
                out.pos.extend(l.position.map(round4));
                out.quat.extend(l.orientation.map(round4));
                out.parent_end.extend(l.parent_end.map(round4));
                out.child_end.extend(l.child_end.map(round4));
                let p = match l.parent {
                    Some(p) if p < limbs => p as i32,
                    Some(p) => {
                        return Err(ViewerError::Recording(format!(
                            "frame {k}: parent {p} out of range (limbs: {limbs})"
                        )))
                    }
                    None => -1,
                };
                out.parent.push(p);
                out.gust.extend(l.gust.unwrap_or([0.0; 3]).map(round4));
                reward += l.reward as f64;
            }
            out.reward_mean.push((reward / limbs.max(1) as f64) as f32);
        }
        Ok(out)
    }

    /// Root of limb `i`'s assembly in frame `k` (itself when it has no parent).
    pub fn root_of(&self, k: usize, i: usize) -> usize {
        let mut r = i;
        for _ in 0..=self.limbs {
            match self.parent[k * self.limbs + r] {
                p if p < 0 => return r,
                p => r = p as usize,
            }
        }
        r
    }

    /// Sizes of the assemblies in frame `k`, largest first.
    pub fn assembly_sizes(&self, k: usize) -> Vec<usize> {
        let mut counts = vec![0usize; self.limbs];
        for i in 0..self.limbs {
            counts[self.root_of(k, i)] += 1;
        }
        let mut sizes: Vec<usize> = counts.into_iter().filter(|&c| c > 0).collect();
        sizes.sort_unstable_by(|a, b| b.cmp(a));
        sizes
    }

    /// Centre (m, world) of the 3-vector `v` of limb `i` in frame `k`.
    pub fn vec3(v: &[f32], limbs: usize, k: usize, i: usize) -> [f32; 3] {
        let o = (k * limbs + i) * 3;
        [v[o], v[o + 1], v[o + 2]]
    }

    /// Mean centre of mass (m, world) of all limbs in frame `k`.
    pub fn centroid(&self, k: usize) -> [f32; 3] {
        let mut c = [0.0f32; 3];
        for i in 0..self.limbs {
            let p = Self::vec3(&self.pos, self.limbs, k, i);
            for d in 0..3 {
                c[d] += p[d] / self.limbs.max(1) as f32;
            }
        }
        c
    }
}

/// The assembly palette shared by the HTML viewer and the software renderer (sRGB);
/// an assembly takes the entry of its root limb's index modulo the length.
pub const PALETTE: [[u8; 3]; 16] = [
    [0xe6, 0x19, 0x4b],
    [0x3c, 0xb4, 0x4b],
    [0x43, 0x63, 0xd8],
    [0xf5, 0x82, 0x31],
    [0x91, 0x1e, 0xb4],
    [0x46, 0xf0, 0xf0],
    [0xf0, 0x32, 0xe6],
    [0xbc, 0xf6, 0x0c],
    [0xfa, 0xbe, 0xbe],
    [0x00, 0x80, 0x80],
    [0xe6, 0xbe, 0xff],
    [0x9a, 0x63, 0x24],
    [0xff, 0xfa, 0xc8],
    [0x80, 0x00, 0x00],
    [0xaa, 0xff, 0xc3],
    [0x80, 0x80, 0x00],
];

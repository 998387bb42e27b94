//! A batch's level plan ([`limbs_policy::LevelPlan`]) as index tensors on a device.

use burn::prelude::*;
use limbs_policy::LevelPlan;
use limbs_sim::Forest;

/// Index tensors of a [`LevelPlan`] on one device.
#[derive(Debug, Clone)]
pub struct DevicePlan {
    /// `levels[d]` as an Int tensor.
    pub levels: Vec<Tensor<1, Int>>,
    /// `parent_pos[d]` as an Int tensor (empty tensor at d = 0).
    pub parent_pos: Vec<Tensor<1, Int>>,
    /// For each row, its position in the concatenation of all levels (to restore row order).
    pub inverse: Tensor<1, Int>,
    /// Length of every level.
    pub sizes: Vec<usize>,
    /// Number of rows.
    pub num_rows: usize,
    /// The assemblies, for the attention kinds (a plan made from a [`Forest`]).
    pub assemblies: Option<Assemblies>,
}

/// Which rows attend to which, as tensors: every pair of rows of a batch.
#[derive(Debug, Clone)]
pub struct Assemblies {
    /// `[rows, rows]`: 0 where the two rows are limbs of one assembly, −1e9 elsewhere (a
    /// softmax weight that underflows to 0).
    pub mask: Tensor<2>,
    /// `[rows · rows]`: the pair's relation in its assembly tree (`attn-graph`'s bias
    /// index: 0 the same limb, 1 the key the query's parent, 2 its child, `1 + d` for tree
    /// distance `d` up to 7, 8 farther), found by a breadth-first search; 0 across
    /// assemblies (masked out).
    pub relation: Tensor<1, Int>,
}

impl ToDevice for Forest {
    fn to_device(&self, device: &Device) -> DevicePlan {
        let rows = self.len();
        let parents = self.parents();
        let mut neighbours = vec![Vec::new(); rows];
        for (i, &p) in parents.iter().enumerate() {
            if p >= 0 {
                neighbours[i].push(p as usize);
                neighbours[p as usize].push(i);
            }
        }
        let mut mask = vec![-1e9f32; rows * rows];
        let mut relation = vec![0i64; rows * rows];
        for i in 0..rows {
            let mut dist = vec![usize::MAX; rows];
            dist[i] = 0;
            let mut queue = std::collections::VecDeque::from([i]);
            while let Some(a) = queue.pop_front() {
                for &b in &neighbours[a] {
                    if dist[b] == usize::MAX {
                        dist[b] = dist[a] + 1;
                        queue.push_back(b);
                    }
                }
            }
            for j in 0..rows {
                if dist[j] == usize::MAX {
                    continue;
                }
                mask[i * rows + j] = 0.0;
                relation[i * rows + j] = if i == j {
                    0
                } else if parents[i] == j as i32 {
                    1
                } else if parents[j] == i as i32 {
                    2
                } else {
                    (1 + dist[j]).min(8) as i64
                };
            }
        }
        let mut plan = LevelPlan::of(self).to_device(device);
        plan.assemblies = Some(Assemblies {
            mask: Tensor::<2>::from_data(TensorData::new(mask, [rows, rows]), device),
            relation: Tensor::<1, Int>::from_data(TensorData::new(relation, [rows * rows]), device),
        });
        plan
    }
}

/// Uploading a plan to a device.
pub trait ToDevice {
    /// The plan's index tensors on `device`.
    fn to_device(&self, device: &Device) -> DevicePlan;
}

impl ToDevice for LevelPlan {
    fn to_device(&self, device: &Device) -> DevicePlan {
        let int = |v: &[u32]| {
            let data: Vec<i64> = v.iter().map(|&x| x as i64).collect();
            Tensor::<1, Int>::from_data(TensorData::new(data, [v.len()]), device)
        };
        let mut inverse = vec![0u32; self.num_rows];
        let mut k = 0u32;
        for rows in &self.levels {
            for &r in rows {
                inverse[r as usize] = k;
                k += 1;
            }
        }
        DevicePlan {
            levels: self.levels.iter().map(|l| int(l)).collect(),
            parent_pos: self.parent_pos.iter().map(|p| int(p)).collect(),
            inverse: int(&inverse),
            sizes: self.levels.iter().map(|l| l.len()).collect(),
            num_rows: self.num_rows,
            assemblies: None,
        }
    }
}

//! A batch's level plan ([`limbs_policy::LevelPlan`]) as index tensors on a device.

use burn::prelude::*;
use limbs_policy::LevelPlan;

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
        }
    }
}

//! Message-passing plans: the assembly forests of a batch, cut into depth levels.
//!
//! A batch is a list of *rows* (one per limb per environment step). Each row has a parent
//! row or none. A [`LevelPlan`] groups rows by depth (roots at depth 0) so that a network
//! can be evaluated one level at a time, batched across every tree of the batch: leaves to
//! root for bottom-up messages, root to leaves for top-down ones.

use limbs_sim::Forest;

/// The level structure of one batch.
#[derive(Debug, Clone)]
pub struct LevelPlan {
    /// Rows per level, in ascending row order within a level: `levels[d]` are the rows at depth d.
    pub levels: Vec<Vec<u32>>,
    /// For each level d ≥ 1 and each of its rows, the position of its parent inside `levels[d-1]`.
    pub parent_pos: Vec<Vec<u32>>,
    /// Number of rows.
    pub num_rows: usize,
}

impl LevelPlan {
    /// Builds the plan from `parent[r]` = parent row of row r, or −1. The parent pointers
    /// must form a forest (no cycles), which the arena guarantees.
    pub fn from_parents(parent: &[i32]) -> Self {
        Self::of(&Forest::from_parents(parent).expect("parent pointers that form a forest"))
    }

    /// The plan of a batch's assembly graph.
    pub fn of(forest: &Forest) -> Self {
        let n = forest.len();
        let parent = forest.parents();
        let depth = forest.depth();
        let max_depth = forest.levels().saturating_sub(1) as u32;
        let mut levels = vec![Vec::new(); if n == 0 { 0 } else { max_depth as usize + 1 }];
        let mut pos_in_level = vec![0u32; n];
        for r in 0..n {
            let l = &mut levels[depth[r] as usize];
            pos_in_level[r] = l.len() as u32;
            l.push(r as u32);
        }
        let parent_pos = levels
            .iter()
            .enumerate()
            .map(|(d, rows)| {
                if d == 0 {
                    Vec::new()
                } else {
                    rows.iter()
                        .map(|&r| pos_in_level[parent[r as usize] as usize])
                        .collect()
                }
            })
            .collect();
        Self {
            levels,
            parent_pos,
            num_rows: n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_of_a_small_forest() {
        // Rows 0..6: 0 <- 1 <- 2, 0 <- 3, 4 alone, 5 <- (child of 4).
        let plan = LevelPlan::from_parents(&[-1, 0, 1, 0, -1, 4]);
        assert_eq!(plan.levels, vec![vec![0, 4], vec![1, 3, 5], vec![2]]);
        assert_eq!(plan.parent_pos, vec![vec![], vec![0, 0, 1], vec![0]]);
    }
}

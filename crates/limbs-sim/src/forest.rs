//! The assembly graph of a batch of limb rows: the one graph type that travels from the
//! arenas through the agent, the rollout and the update to the networks.
//!
//! A batch is a list of *rows*, one per limb of an arena at a step; an arena's limbs are a
//! contiguous *block* of rows, and its assemblies are trees inside the block. A [`Forest`]
//! holds, for every row, its parent row (batch-wide, −1 for a root), its depth in its tree
//! and its tree's root row (the assembly's id): built once per step by the arena batch
//! ([`crate::VecEnv::forest`]) from each arena's [`AssemblyGraph`], concatenated by the
//! rollout and cut into minibatches by the update without deriving anything again.

use std::ops::Range;

use crate::error::{SimError, SimResult};
use crate::graph::AssemblyGraph;

/// Parent, depth and root of every row of a batch; see the module docs.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Forest {
    parents: Vec<i32>,
    depth: Vec<u32>,
    roots: Vec<u32>,
}

impl Forest {
    /// An empty forest; [`Forest::clear`] keeps its buffers for the next batch.
    pub fn new() -> Self {
        Self::default()
    }

    /// Makes room for exactly `rows` more rows (a batch whose size is known).
    pub fn reserve(&mut self, rows: usize) {
        self.parents.reserve_exact(rows);
        self.depth.reserve_exact(rows);
        self.roots.reserve_exact(rows);
    }

    /// Removes every row, keeping the buffers.
    pub fn clear(&mut self) {
        self.parents.clear();
        self.depth.clear();
        self.roots.clear();
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.parents.len()
    }

    /// Whether the forest has no rows.
    pub fn is_empty(&self) -> bool {
        self.parents.is_empty()
    }

    /// The parent row of every row, batch-wide (−1: a root).
    pub fn parents(&self) -> &[i32] {
        &self.parents
    }

    /// The depth of every row in its tree (0: a root).
    pub fn depth(&self) -> &[u32] {
        &self.depth
    }

    /// The root row of every row's tree: the id of its assembly.
    pub fn roots(&self) -> &[u32] {
        &self.roots
    }

    /// The number of depth levels (the deepest row's depth + 1; 0 for no rows).
    pub fn levels(&self) -> usize {
        self.depth.iter().max().map_or(0, |&d| d as usize + 1)
    }

    /// Appends an arena's limbs as a block of rows.
    pub fn push_graph(&mut self, graph: &AssemblyGraph) {
        let base = self.len() as u32;
        for i in 0..graph.len() {
            self.parents
                .push(graph.parent(i).map_or(-1, |p| (base + p as u32) as i32));
            self.depth.push(graph.depth(i) as u32);
            self.roots.push(base + graph.root(i) as u32);
        }
    }

    /// Appends a block of rows whose parents `local` index the block itself (−1: a root):
    /// an arena's `parents` as the arenas and the Python package give them. An index outside
    /// the block, below −1, or a cycle is an error naming the row.
    pub fn push_block(&mut self, local: &[i32]) -> SimResult<()> {
        let n = local.len();
        if let Some((i, &p)) = local
            .iter()
            .enumerate()
            .find(|&(_, &p)| p < -1 || p >= n as i32)
        {
            return Err(SimError::invalid(
                &format!("parents[{i}]"),
                p,
                &format!("-1 (a root) or a row of the block, 0..{n}"),
            ));
        }
        let base = self.len();
        self.parents.extend(
            local
                .iter()
                .map(|&p| if p < 0 { -1 } else { (base as i32) + p }),
        );
        self.depth.resize(base + n, u32::MAX);
        self.roots.resize(base + n, u32::MAX);
        for i in 0..n {
            // Walk up to a row of known depth (or a root), then down again assigning.
            let (mut k, mut up) = (i, 0u32);
            while self.depth[base + k] == u32::MAX && local[k] >= 0 {
                k = local[k] as usize;
                up += 1;
                if up as usize > n {
                    self.parents.truncate(base);
                    self.depth.truncate(base);
                    self.roots.truncate(base);
                    return Err(SimError::invalid(
                        &format!("parents[{i}]"),
                        local[i],
                        "a forest: following parents from this row comes back to it",
                    ));
                }
            }
            let (top, root) = if self.depth[base + k] == u32::MAX {
                (0, (base + k) as u32)
            } else {
                (self.depth[base + k], self.roots[base + k])
            };
            let (mut k, mut d) = (i, top + up);
            while self.depth[base + k] == u32::MAX {
                self.depth[base + k] = d;
                self.roots[base + k] = root;
                if local[k] < 0 {
                    break;
                }
                k = local[k] as usize;
                d = d.saturating_sub(1);
            }
        }
        Ok(())
    }

    /// A forest of `parents` (batch-wide parent rows, −1: a root), checked: every parent a
    /// row of the batch, no cycle.
    pub fn from_parents(parents: &[i32]) -> SimResult<Self> {
        let mut f = Self::new();
        f.push_block(parents)?;
        Ok(f)
    }

    /// Appends rows `rows` of `other`, a block closed under parents (every parent of a row
    /// in `rows` is in `rows`: an arena's limbs at one step, or whole steps of a batch),
    /// renumbered after this forest's rows.
    pub fn extend_from(&mut self, other: &Forest, rows: Range<usize>) {
        let base = self.len() as i64 - rows.start as i64;
        let shift = |r: i64| (r + base) as u32;
        for r in rows.clone() {
            let p = other.parents[r];
            debug_assert!(
                p < 0 || rows.contains(&(p as usize)),
                "row {r}'s parent {p} lies outside the block {rows:?}"
            );
            self.parents
                .push(if p < 0 { -1 } else { shift(p as i64) as i32 });
            self.depth.push(other.depth[r]);
            self.roots.push(shift(other.roots[r] as i64));
        }
    }

    /// The parents of rows `rows` indexed within that block (−1: a root): an arena's
    /// `parents` as [`AssemblyGraph::parents`] gives them.
    pub fn local_parents(&self, rows: Range<usize>) -> impl Iterator<Item = i32> + '_ {
        let start = rows.start as i32;
        self.parents[rows]
            .iter()
            .map(move |&p| if p < 0 { -1 } else { p - start })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_block_gets_depths_and_roots_and_blocks_renumber() {
        // 0 <- 1 <- 2, 0 <- 3, 4 alone, 5 under 4.
        let local = [-1, 0, 1, 0, -1, 4];
        let mut f = Forest::new();
        f.push_block(&local).unwrap();
        f.push_block(&local).unwrap();
        assert_eq!(f.len(), 12);
        assert_eq!(&f.parents()[6..], &[-1, 6, 7, 6, -1, 10]);
        assert_eq!(&f.depth()[..6], &[0, 1, 2, 1, 0, 1]);
        assert_eq!(&f.roots()[6..], &[6, 6, 6, 6, 10, 10]);
        assert_eq!(f.levels(), 3);
        assert_eq!(f.local_parents(6..12).collect::<Vec<_>>(), local);
        let mut g = Forest::new();
        g.extend_from(&f, 6..12);
        assert_eq!(g, Forest::from_parents(&local).unwrap());
    }

    #[test]
    fn an_arena_graph_is_the_block_of_its_parents() {
        let mut graph = AssemblyGraph::new(5);
        assert!(graph.link(0, 1) && graph.link(1, 2) && graph.link(0, 3));
        let mut a = Forest::new();
        a.push_graph(&graph);
        a.push_graph(&graph);
        let mut b = Forest::new();
        b.push_block(graph.parents()).unwrap();
        b.push_block(graph.parents()).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn bad_parents_are_errors_naming_the_row() {
        let e = Forest::from_parents(&[-1, 5]).unwrap_err().to_string();
        assert!(e.contains("parents[1]") && e.contains("0..2"), "{e}");
        let e = Forest::from_parents(&[1, 2, 0]).unwrap_err().to_string();
        assert!(e.contains("parents[0]") && e.contains("forest"), "{e}");
        let mut f = Forest::from_parents(&[-1]).unwrap();
        assert!(f.push_block(&[-2]).is_err());
        assert_eq!(
            f,
            Forest::from_parents(&[-1]).unwrap(),
            "a refused block adds nothing"
        );
    }
}

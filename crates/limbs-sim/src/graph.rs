//! The assembly graph: which limb's child end is docked on which limb's parent end.
//!
//! The graph is a forest. Each limb has at most one parent (the limb whose parent end holds
//! its child end) and any number of children. An *assembly* is one tree; its *root* is the
//! limb without a parent. The environment outputs this graph beside the observations so that
//! a policy can route messages along it; it is not a sensor.

/// Parent pointers plus derived views (children, roots, depths, topological order),
/// rebuilt without allocation after every change.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AssemblyGraph {
    parent: Vec<i32>,
    child_offsets: Vec<u32>,
    children: Vec<u32>,
    root: Vec<u32>,
    depth: Vec<u32>,
    order: Vec<u32>,
    assembly: Vec<u32>,
    assembly_sizes: Vec<u32>,
    scratch: Vec<u32>,
}

impl AssemblyGraph {
    /// A graph of `n` separate limbs.
    pub fn new(n: usize) -> Self {
        let mut g = Self {
            parent: vec![-1; n],
            ..Self::default()
        };
        g.rebuild();
        g
    }

    /// Number of limbs.
    pub fn len(&self) -> usize {
        self.parent.len()
    }

    /// Whether the graph has no limbs.
    pub fn is_empty(&self) -> bool {
        self.parent.is_empty()
    }

    /// Parent of limb `i`, if its child end is docked.
    #[inline]
    pub fn parent(&self, i: usize) -> Option<usize> {
        let p = self.parent[i];
        (p >= 0).then_some(p as usize)
    }

    /// Parent index per limb, −1 for none (the layout policies consume).
    pub fn parents(&self) -> &[i32] {
        &self.parent
    }

    /// Children of limb `i` (limbs whose child ends are docked on its parent end), ascending.
    #[inline]
    pub fn children(&self, i: usize) -> &[u32] {
        &self.children[self.child_offsets[i] as usize..self.child_offsets[i + 1] as usize]
    }

    /// CSR offsets into [`Self::children_flat`]: limb i's children are
    /// `children_flat[offsets[i]..offsets[i+1]]`.
    pub fn child_offsets(&self) -> &[u32] {
        &self.child_offsets
    }

    /// All children lists, concatenated in limb order.
    pub fn children_flat(&self) -> &[u32] {
        &self.children
    }

    /// Root limb of limb `i`'s assembly.
    #[inline]
    pub fn root(&self, i: usize) -> usize {
        self.root[i] as usize
    }

    /// Number of joints between limb `i` and its root (0 for a root).
    #[inline]
    pub fn depth(&self, i: usize) -> usize {
        self.depth[i] as usize
    }

    /// Limbs ordered by depth, roots first; iterate it reversed to visit leaves before parents.
    pub fn topological_order(&self) -> &[u32] {
        &self.order
    }

    /// Whether limbs `i` and `j` belong to the same assembly.
    #[inline]
    pub fn same_assembly(&self, i: usize, j: usize) -> bool {
        self.root[i] == self.root[j]
    }

    /// Index (0..num_assemblies, numbered by ascending root index) of limb `i`'s assembly.
    #[inline]
    pub fn assembly_of(&self, i: usize) -> usize {
        self.assembly[i] as usize
    }

    /// Number of assemblies (a lone limb counts as one).
    pub fn num_assemblies(&self) -> usize {
        self.assembly_sizes.len()
    }

    /// Limb count of each assembly, indexed as [`Self::assembly_of`].
    pub fn assembly_sizes(&self) -> &[u32] {
        &self.assembly_sizes
    }

    /// Adds, for every assembly of `k` limbs, `k` to `counts[k - 1]`: how many limbs are in
    /// assemblies of each size (`counts` needs at least [`Self::len`] entries).
    pub fn count_limbs_by_assembly_size(&self, counts: &mut [f64]) {
        for &s in &self.assembly_sizes {
            counts[s as usize - 1] += s as f64;
        }
    }

    /// Size of the largest assembly.
    pub fn max_assembly_size(&self) -> usize {
        self.assembly_sizes.iter().copied().max().unwrap_or(0) as usize
    }

    /// Whether docking `child`'s child end on `parent`'s parent end is allowed: `child` must
    /// have no parent and the two must be in different assemblies (no cycles).
    pub fn can_link(&self, parent: usize, child: usize) -> bool {
        parent != child && self.parent[child] < 0 && !self.same_assembly(parent, child)
    }

    /// Docks `child` under `parent`. Returns false (and changes nothing) if not allowed.
    pub fn link(&mut self, parent: usize, child: usize) -> bool {
        if !self.can_link(parent, child) {
            return false;
        }
        self.parent[child] = parent as i32;
        self.rebuild();
        true
    }

    /// Releases `child` from its parent. Returns the former parent.
    pub fn unlink(&mut self, child: usize) -> Option<usize> {
        let p = self.parent(child)?;
        self.parent[child] = -1;
        self.rebuild();
        Some(p)
    }

    /// Recomputes every derived view from the parent pointers.
    fn rebuild(&mut self) {
        let n = self.parent.len();
        // Children in CSR form (counting sort keeps them ascending).
        self.child_offsets.clear();
        self.child_offsets.resize(n + 1, 0);
        for &p in &self.parent {
            if p >= 0 {
                self.child_offsets[p as usize + 1] += 1;
            }
        }
        for i in 0..n {
            self.child_offsets[i + 1] += self.child_offsets[i];
        }
        self.children.clear();
        self.children.resize(self.child_offsets[n] as usize, 0);
        self.scratch.clear();
        self.scratch.extend_from_slice(&self.child_offsets[..n]);
        for (c, &p) in self.parent.iter().enumerate() {
            if p >= 0 {
                let slot = &mut self.scratch[p as usize];
                self.children[*slot as usize] = c as u32;
                *slot += 1;
            }
        }
        // Roots and depths by walking parent pointers (the forest has no cycles).
        self.root.clear();
        self.depth.clear();
        let mut max_depth = 0;
        for i in 0..n {
            let (mut r, mut d) = (i, 0u32);
            while self.parent[r] >= 0 {
                r = self.parent[r] as usize;
                d += 1;
                debug_assert!(d as usize <= n, "cycle in assembly graph");
            }
            self.root.push(r as u32);
            self.depth.push(d);
            max_depth = max_depth.max(d);
        }
        // Topological order: counting sort by depth (stable, so ascending index within a level).
        self.scratch.clear();
        self.scratch.resize(max_depth as usize + 2, 0);
        for &d in &self.depth {
            self.scratch[d as usize + 1] += 1;
        }
        for k in 0..=max_depth as usize {
            self.scratch[k + 1] += self.scratch[k];
        }
        self.order.clear();
        self.order.resize(n, 0);
        for i in 0..n {
            let slot = &mut self.scratch[self.depth[i] as usize];
            self.order[*slot as usize] = i as u32;
            *slot += 1;
        }
        // Assemblies numbered by ascending root index.
        self.assembly.clear();
        self.assembly.resize(n, 0);
        self.assembly_sizes.clear();
        self.scratch.clear();
        self.scratch.resize(n, u32::MAX);
        for i in 0..n {
            if self.parent[i] < 0 {
                self.scratch[i] = self.assembly_sizes.len() as u32;
                self.assembly_sizes.push(0);
            }
        }
        for i in 0..n {
            let a = self.scratch[self.root[i] as usize];
            self.assembly[i] = a;
            self.assembly_sizes[a as usize] += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn link_builds_trees_and_refuses_cycles() {
        let mut g = AssemblyGraph::new(5);
        assert!(g.link(0, 1));
        assert!(g.link(0, 2));
        assert!(g.link(1, 3));
        assert_eq!(g.children(0), &[1, 2]);
        assert_eq!(g.root(3), 0);
        assert_eq!(g.depth(3), 2);
        assert_eq!(g.num_assemblies(), 2);
        assert_eq!(g.max_assembly_size(), 4);
        let mut by_size = [0.0; 5];
        g.count_limbs_by_assembly_size(&mut by_size);
        assert_eq!(by_size, [1.0, 0.0, 0.0, 4.0, 0.0]);
        // 3 is in 0's tree: docking 0 under 3 would close a cycle.
        assert!(!g.link(3, 0));
        // 1 already has a parent.
        assert!(!g.link(4, 1));
        assert!(g.link(4, 0));
        assert_eq!(g.root(3), 4);
        let order = g.topological_order();
        assert_eq!(order[0], 4);
        for &i in order {
            if let Some(p) = g.parent(i as usize) {
                let pos = |x: usize| order.iter().position(|&o| o as usize == x).unwrap();
                assert!(pos(p) < pos(i as usize));
            }
        }
        assert_eq!(g.unlink(0), Some(4));
        assert_eq!(g.root(3), 0);
        assert_eq!(g.unlink(0), None);
    }
}

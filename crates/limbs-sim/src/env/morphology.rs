//! Step 2 of a step: the morphology actions. Every `unlink` in ascending limb order, then
//! every `link`, each docking the nearest free child end within the magnet's range.

use super::*;

impl Env {
    pub(super) fn apply_morphology(&mut self, actions: &[LimbAction]) {
        for (i, a) in actions.iter().enumerate() {
            let Some(parent) = self.graph.parent(i).filter(|_| a.unlink) else {
                continue;
            };
            if let Some(joint) = self.docks[i].take().and_then(|d| d.joint) {
                self.world.remove_impulse_joint(joint);
            }
            let (world, colliders) = (&mut self.world, &self.colliders);
            self.exclusions.allow(world, colliders, parent, i);
            for &sibling in self.graph.children(parent) {
                self.exclusions.allow(world, colliders, sibling as usize, i);
            }
            self.graph.unlink(i);
        }
        let range = self.cfg.limb.magnet_range * self.cfg.limb.length;
        let half = 0.5 * self.cfg.limb.length;
        for (i, a) in actions.iter().enumerate() {
            if !a.link {
                continue;
            }
            let Some((j, _)) = self.nearest_linkable(i, range) else {
                continue;
            };
            let dock =
                physics::create_dock(&mut self.world, self.bodies[i], self.bodies[j], half, false);
            self.docks[j] = Some(dock);
            let (world, bodies, colliders) = (&mut self.world, &self.bodies, &self.colliders);
            self.exclusions.exclude(world, bodies, colliders, i, j);
            for &sibling in self.graph.children(i) {
                self.exclusions
                    .exclude(world, bodies, colliders, j, sibling as usize);
            }
            self.graph.link(i, j);
        }
    }

    /// Nearest child end that limb `i` could link to within `range` metres of its parent end:
    /// `(limb, squared distance)`. Ties go to the lower index.
    pub(super) fn nearest_linkable(&self, i: usize, range: f32) -> Option<(usize, f32)> {
        let p = self.states[i].parent_end;
        let mut best: Option<(usize, f32)> = None;
        let r2 = range * range;
        for j in 0..self.states.len() {
            if !self.graph.can_link(i, j) {
                continue;
            }
            let d2 = dist2(p, self.states[j].child_end);
            if d2 <= r2 && best.is_none_or(|(_, b)| d2 < b) {
                best = Some((j, d2));
            }
        }
        best
    }
}

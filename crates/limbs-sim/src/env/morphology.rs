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
            let once_apart = self.cfg.world.unlink_contacts == UnlinkContacts::OnceApart;
            let (world, colliders) = (&mut self.world, &self.colliders);
            let siblings = self.graph.children(parent).iter().map(|&c| c as usize);
            for other in std::iter::once(parent).chain(siblings).filter(|&o| o != i) {
                if once_apart {
                    self.separating.push((other, i));
                } else {
                    self.exclusions.allow(world, colliders, other, i);
                }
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

    /// Switches the contacts of unlinked pairs back on once their capsules no longer overlap
    /// (`world.unlink_contacts = "once_apart"`); a pair docked again, or become siblings,
    /// stays excluded by its new link.
    pub(super) fn release_separated_pairs(&mut self) {
        if self.separating.is_empty() {
            return;
        }
        let half = self.cfg.limb.half_segment();
        let touching = 2.0 * self.cfg.limb.radius;
        let mut k = 0;
        while k < self.separating.len() {
            let (a, b) = self.separating[k];
            let g = &self.graph;
            let related = g.parent(a) == Some(b)
                || g.parent(b) == Some(a)
                || (g.parent(a).is_some() && g.parent(a) == g.parent(b));
            let (pa, qa) = self.states[a].segment(half);
            let (pb, qb) = self.states[b].segment(half);
            let apart = segment_segment_distance(pa, qa, pb, qb) >= touching;
            if related || apart {
                if !related {
                    self.exclusions
                        .allow(&mut self.world, &self.colliders, a, b);
                }
                self.separating.swap_remove(k);
            } else {
                k += 1;
            }
        }
    }

    /// Nearest child end that limb `i` could link to within `range` metres of its parent end:
    /// `(limb, squared distance)`. Ties go to the lower index. None once `i` holds
    /// `limb.max_children` children (when that is not 0).
    pub(super) fn nearest_linkable(&self, i: usize, range: f32) -> Option<(usize, f32)> {
        let cap = self.cfg.limb.max_children as usize;
        if cap > 0 && self.graph.children(i).len() >= cap {
            return None;
        }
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

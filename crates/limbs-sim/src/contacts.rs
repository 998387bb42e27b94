//! Which limbs may not touch: a docked child and its parent (their ends overlap at the
//! joint), and siblings docked on the same parent end (their child ends overlap there).
//!
//! The exclusions are Rapier collision groups: limb `i < 31` is the only member of group
//! `i`, and its filter lacks the groups of the limbs it must not touch; the ground and any
//! limb from index 31 on are members of group 32 ([`ALWAYS`]), which every filter keeps.
//! Changing a collider's groups sends the pair through Rapier's full narrow-phase update
//! (no per-step hook: a contact-filter hook would skip contact recycling for the pair, and
//! on that path a capsule lying still on a box creeps into a roll, measured 0.09 m/s after
//! 6 s). A pair with a limb of index 31 or more has no bit of its own, so it gets a
//! constraint-free joint with contacts disabled instead (the mechanism this module
//! replaced, kept for arenas of more than 31 limbs; `limbs bench` measured the groups
//! faster, see `BENCHMARKS.md`).

use rapier3d::prelude::*;

/// Limbs with an index below this have a collision group of their own.
pub const GROUPED_LIMBS: usize = 31;

/// The group of the ground and of limbs without a group of their own: touches everything.
pub const ALWAYS: Group = Group::GROUP_32;

/// Collision groups of the ground colliders.
pub fn ground_groups() -> InteractionGroups {
    InteractionGroups::new(ALWAYS, Group::ALL, InteractionTestMode::And)
}

/// Collision groups of limb `index` when it may touch every other limb.
pub fn limb_groups(index: usize) -> InteractionGroups {
    InteractionGroups::new(membership(index), Group::ALL, InteractionTestMode::And)
}

fn membership(index: usize) -> Group {
    if index < GROUPED_LIMBS {
        Group::from_bits_retain(1 << index)
    } else {
        ALWAYS
    }
}

/// The set of limb pairs whose contacts are off, kept in the Rapier world.
#[derive(Debug, Clone, Default)]
pub struct ContactExclusions {
    /// Per limb below [`GROUPED_LIMBS`]: bit `j` set when it may not touch limb `j`.
    masks: Vec<u32>,
    /// Pairs with a limb of index [`GROUPED_LIMBS`] or more: (lower, higher index, joint).
    joints: Vec<(u32, u32, ImpulseJointHandle)>,
}

impl ContactExclusions {
    /// No exclusions among `num_limbs` limbs (the world's colliders must agree: fresh limbs
    /// are built with [`limb_groups`]).
    pub fn new(num_limbs: usize) -> Self {
        Self {
            masks: vec![0; num_limbs.min(GROUPED_LIMBS)],
            joints: Vec::new(),
        }
    }

    /// Forgets every exclusion (for a freshly built world).
    pub fn clear(&mut self) {
        self.masks.iter_mut().for_each(|m| *m = 0);
        self.joints.clear();
    }

    /// Whether limbs `a` and `b` may not touch.
    pub fn is_excluded(&self, a: usize, b: usize) -> bool {
        let (lo, hi) = (a.min(b), a.max(b));
        if hi < GROUPED_LIMBS {
            self.masks[lo] & (1 << hi) != 0
        } else {
            self.joints
                .iter()
                .any(|&(x, y, _)| (x as usize, y as usize) == (lo, hi))
        }
    }

    /// Switches contacts between limbs `a` and `b` off (`bodies`/`colliders`: per limb).
    pub fn exclude(
        &mut self,
        world: &mut PhysicsWorld,
        bodies: &[RigidBodyHandle],
        colliders: &[ColliderHandle],
        a: usize,
        b: usize,
    ) {
        if a == b || self.is_excluded(a, b) {
            return;
        }
        let (lo, hi) = (a.min(b), a.max(b));
        if hi < GROUPED_LIMBS {
            self.masks[lo] |= 1 << hi;
            self.masks[hi] |= 1 << lo;
            self.sync(world, colliders, lo);
            self.sync(world, colliders, hi);
        } else {
            let joint = GenericJointBuilder::new(JointAxesMask::empty()).contacts_enabled(false);
            let h = world.insert_impulse_joint(bodies[lo], bodies[hi], joint);
            self.joints.push((lo as u32, hi as u32, h));
        }
    }

    /// Switches contacts between limbs `a` and `b` back on.
    pub fn allow(
        &mut self,
        world: &mut PhysicsWorld,
        colliders: &[ColliderHandle],
        a: usize,
        b: usize,
    ) {
        let (lo, hi) = (a.min(b), a.max(b));
        if hi < GROUPED_LIMBS {
            if self.masks[lo] & (1 << hi) == 0 {
                return;
            }
            self.masks[lo] &= !(1 << hi);
            self.masks[hi] &= !(1 << lo);
            self.sync(world, colliders, lo);
            self.sync(world, colliders, hi);
        } else if let Some(k) = self
            .joints
            .iter()
            .position(|&(x, y, _)| (x as usize, y as usize) == (lo, hi))
        {
            let (_, _, h) = self.joints.swap_remove(k);
            world.remove_impulse_joint(h);
        }
    }

    fn sync(&self, world: &mut PhysicsWorld, colliders: &[ColliderHandle], i: usize) {
        let filter = Group::ALL.difference(Group::from_bits_retain(self.masks[i]));
        world.colliders[colliders[i]].set_collision_groups(InteractionGroups::new(
            membership(i),
            filter,
            InteractionTestMode::And,
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world_with_limbs(n: usize) -> (PhysicsWorld, Vec<RigidBodyHandle>, Vec<ColliderHandle>) {
        let mut world = PhysicsWorld::new();
        let (mut bodies, mut colliders) = (Vec::new(), Vec::new());
        for i in 0..n {
            let (b, c) = world.insert(
                RigidBodyBuilder::dynamic(),
                ColliderBuilder::ball(0.1).collision_groups(limb_groups(i)),
            );
            bodies.push(b);
            colliders.push(c);
        }
        (world, bodies, colliders)
    }

    fn groups_test(world: &PhysicsWorld, colliders: &[ColliderHandle], a: usize, b: usize) -> bool {
        let ga = world.colliders[colliders[a]].collision_groups();
        let gb = world.colliders[colliders[b]].collision_groups();
        ga.test(gb)
    }

    #[test]
    fn grouped_pairs_are_filtered_by_groups_and_others_by_joints() {
        let (mut world, bodies, colliders) = world_with_limbs(34);
        let mut ex = ContactExclusions::new(34);
        ex.exclude(&mut world, &bodies, &colliders, 3, 7);
        ex.exclude(&mut world, &bodies, &colliders, 7, 30);
        ex.exclude(&mut world, &bodies, &colliders, 2, 32);
        assert!(!groups_test(&world, &colliders, 3, 7));
        assert!(!groups_test(&world, &colliders, 30, 7));
        assert!(groups_test(&world, &colliders, 3, 30), "not excluded");
        assert!(
            groups_test(&world, &colliders, 3, 31),
            "no group of its own"
        );
        let ground = ground_groups();
        for &c in &colliders {
            assert!(world.colliders[c].collision_groups().test(ground));
        }
        assert_eq!(world.impulse_joints.len(), 1, "only the ungrouped pair");
        assert!(ex.is_excluded(32, 2) && ex.is_excluded(7, 3) && !ex.is_excluded(3, 30));

        ex.allow(&mut world, &colliders, 7, 3);
        ex.allow(&mut world, &colliders, 32, 2);
        assert!(groups_test(&world, &colliders, 3, 7));
        assert!(!groups_test(&world, &colliders, 7, 30), "untouched");
        assert_eq!(world.impulse_joints.len(), 0);
        assert!(!ex.is_excluded(2, 32));
    }
}

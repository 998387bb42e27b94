//! The Rapier side of the arena: building the world (ground boxes, limb capsules), docking
//! joints, and the contact-free pairing of siblings that keeps linked limbs from fighting
//! their joints.
//!
//! Design facts this module relies on (measured on Rapier 0.36, see `docs/physics.md`):
//! impulse ball joints with contacts disabled are stable where multibody joints blew up;
//! creating a stiff joint across a gap throws limbs, so a new dock starts with its anchor
//! where the child end already is and slides it to the parent end; CCD is off (tiles are
//! thick and the speed cap keeps limbs from tunnelling).

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::*;

use crate::config::EnvConfig;
use crate::terrain::Terrain;

/// `user_data` of ground colliders; limb colliders carry their limb index.
pub const GROUND_USER_DATA: u128 = u128::MAX;

/// Inserts a joint that constrains nothing and only disables contacts between two
/// siblings (limbs docked on the same parent end, whose child ends overlap there).
///
/// A contact-filter hook would do the same, but in Rapier 0.36 any pair with an active
/// hook skips contact recycling and is recomputed every step, and on that path a capsule
/// lying still on a box creeps into a roll (measured: 0.09 m/s after 6 s). Jointed pairs
/// keep the fast, exact path.
pub fn insert_sibling_guard(
    world: &mut PhysicsWorld,
    a: RigidBodyHandle,
    b: RigidBodyHandle,
) -> ImpulseJointHandle {
    let joint = GenericJointBuilder::new(JointAxesMask::empty()).contacts_enabled(false);
    world.insert_impulse_joint(a, b, joint)
}

/// A dock being eased in (or finished): the joint and the path of its parent-side anchor.
#[derive(Debug, Clone, Copy)]
pub struct Dock {
    /// The ball joint between parent (body 1) and child (body 2).
    pub joint: ImpulseJointHandle,
    /// Parent-frame anchor at creation: where the child end was (m, parent frame).
    pub start_anchor: Vector,
    /// Control steps of easing done.
    pub steps_done: u32,
    /// Control steps the easing lasts (0: docked at once).
    pub steps_total: u32,
}

impl Dock {
    /// Whether the anchor has reached the parent end.
    pub fn is_complete(&self) -> bool {
        self.steps_done >= self.steps_total
    }
}

/// A fresh Rapier world with the configured gravity, step and solver settings.
pub fn new_world(cfg: &EnvConfig) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -cfg.world.gravity);
    let ip = &mut world.integration_parameters;
    ip.dt = cfg.world.dt;
    ip.num_solver_iterations = cfg.world.substeps;
    ip.max_ccd_substeps = 0;
    world
}

/// Inserts the ground boxes of `terrain` as fixed colliders.
pub fn insert_ground(world: &mut PhysicsWorld, terrain: &Terrain, friction: f32) {
    for b in terrain.boxes() {
        let half = Vector::new(
            0.5 * (b.max[0] - b.min[0]),
            0.5 * (b.max[1] - b.min[1]),
            0.5 * (b.max[2] - b.min[2]),
        );
        let centre = Vector::new(
            0.5 * (b.max[0] + b.min[0]),
            0.5 * (b.max[1] + b.min[1]),
            0.5 * (b.max[2] + b.min[2]),
        );
        let collider = ColliderBuilder::cuboid(half.x, half.y, half.z)
            .translation(centre)
            .friction(friction)
            .restitution(0.0)
            .user_data(GROUND_USER_DATA)
            .build();
        world.insert_collider(collider, None);
    }
}

/// Inserts limb `index` as a dynamic capsule at `position` (m) with `orientation`.
///
/// Mass properties are set explicitly: `limb.mass` at the centre, the inertia of a solid
/// cylinder of the tip-to-tip length about the perpendicular axes, and about the long axis
/// the larger of ½·m·r² and `limb.min_axial_inertia`. Under water the drag coefficients
/// become the bodies' damping.
pub fn insert_limb(
    world: &mut PhysicsWorld,
    cfg: &EnvConfig,
    index: usize,
    position: Vector,
    orientation: Rotation,
) -> RigidBodyHandle {
    let l = &cfg.limb;
    let (lin_damp, ang_damp) = if cfg.water.enabled {
        (cfg.water.linear_drag, cfg.water.angular_drag)
    } else {
        (0.0, 0.0)
    };
    let perp = l.mass * (3.0 * l.radius * l.radius + l.length * l.length) / 12.0;
    let axial = (0.5 * l.mass * l.radius * l.radius).max(l.min_axial_inertia);
    let body = RigidBodyBuilder::dynamic()
        .pose(Pose::from_parts(position, orientation))
        .can_sleep(false)
        .ccd_enabled(false)
        .gyroscopic_forces_enabled(true)
        .linear_damping(lin_damp)
        .angular_damping(ang_damp)
        .additional_mass_properties(MassProperties::new(
            Vector::ZERO,
            l.mass,
            Vector::new(perp, perp, axial),
        ));
    let collider = ColliderBuilder::capsule_z(l.half_segment(), l.radius)
        .density(0.0)
        .friction(cfg.world.friction)
        .restitution(0.0)
        .user_data(index as u128);
    world.insert(body, collider).0
}

/// Creates the ball joint of a new dock. The parent-side anchor starts at `child_tip_world`
/// (so the joint holds at creation) and is eased to the parent end by [`advance_dock`].
pub fn create_dock(
    world: &mut PhysicsWorld,
    parent: RigidBodyHandle,
    child: RigidBodyHandle,
    child_tip_world: Vector,
    half_length: f32,
    steps_total: u32,
) -> Dock {
    let start_anchor = if steps_total == 0 {
        Vector::new(0.0, 0.0, half_length)
    } else {
        world.bodies[parent]
            .position()
            .inverse_transform_point(child_tip_world)
    };
    let joint = SphericalJointBuilder::new()
        .local_anchor1(start_anchor)
        .local_anchor2(Vector::new(0.0, 0.0, -half_length))
        .contacts_enabled(false);
    let joint = world.insert_impulse_joint(parent, child, joint);
    Dock {
        joint,
        start_anchor,
        steps_done: 0,
        steps_total,
    }
}

/// Moves an easing dock's anchor one control step along a smoothstep path to the parent end.
pub fn advance_dock(world: &mut PhysicsWorld, dock: &mut Dock, half_length: f32) {
    if dock.is_complete() {
        return;
    }
    dock.steps_done += 1;
    let t = dock.steps_done as f32 / dock.steps_total as f32;
    let s = t * t * (3.0 - 2.0 * t);
    let target = Vector::new(0.0, 0.0, half_length);
    let anchor = dock.start_anchor + (target - dock.start_anchor) * s;
    if let Some(j) = world.impulse_joints.get_mut(dock.joint, true) {
        j.data.set_local_anchor1(anchor);
    }
}

//! The Rapier side of the arena: building the world (ground boxes, limb capsules) and the
//! docking joints. Which limbs may not touch is [`crate::contacts`].
//!
//! Design facts this module relies on (measured on Rapier 0.36, see `docs/physics.md`):
//! impulse ball joints with contacts disabled are stable where multibody joints blew up;
//! creating a stiff joint across a gap throws limbs, so a new dock starts with its anchor
//! where the child end already is and slides it to the parent end; CCD is off (tiles are
//! thick and the speed cap keeps limbs from tunnelling).

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::prelude::*;

use crate::config::EnvConfig;
use crate::contacts;
use crate::terrain::Terrain;

/// `user_data` of ground colliders; limb colliders carry their limb index.
pub const GROUND_USER_DATA: u128 = u128::MAX;

/// A dock: while `locked` is false the magnet pulls the child end towards the parent end
/// with a bounded force (the pair's contacts are off, see [`crate::contacts`]); once the
/// ends meet a ball joint holds them.
#[derive(Debug, Clone, Copy)]
pub struct Dock {
    /// The ball joint between parent (body 1) and child (body 2), once locked.
    pub joint: Option<ImpulseJointHandle>,
    /// Whether the ball joint holds.
    pub locked: bool,
}

impl Dock {
    /// Whether the ends have met and the ball joint holds.
    pub fn is_complete(&self) -> bool {
        self.locked
    }
}

/// Gap (m) between the tips at which a pulling dock locks into a ball joint.
pub const LOCK_DISTANCE: f32 = 0.03;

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

/// Inserts the ground boxes of `terrain` as fixed colliders with friction `friction` times
/// each box's factor: walls are frictionless, the pit floor has `terrain.pit_friction_factor`
/// (the `Min` combine rule makes a contact take the ground's coefficient when it is lower).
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
            .friction(friction * b.friction_factor)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .restitution(0.0)
            .user_data(GROUND_USER_DATA)
            .collision_groups(contacts::ground_groups())
            .build();
        world.insert_collider(collider, None);
    }
}

/// Inserts limb `index` as a dynamic capsule at `position` (m) with `orientation`; returns
/// its body and collider (collision groups: [`contacts::limb_groups`]).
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
) -> (RigidBodyHandle, ColliderHandle) {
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
        .user_data(index as u128)
        .collision_groups(contacts::limb_groups(index));
    world.insert(body, collider)
}

fn ball_joint(half_length: f32) -> SphericalJointBuilder {
    SphericalJointBuilder::new()
        .local_anchor1(Vector::new(0.0, 0.0, half_length))
        .local_anchor2(Vector::new(0.0, 0.0, -half_length))
        .contacts_enabled(false)
}

/// Starts a dock of `child`'s child end on `parent`'s parent end: locked at once when
/// `locked` (pre-built chains, whose ends already coincide), else pulling.
pub fn create_dock(
    world: &mut PhysicsWorld,
    parent: RigidBodyHandle,
    child: RigidBodyHandle,
    half_length: f32,
    locked: bool,
) -> Dock {
    let joint = locked.then(|| world.insert_impulse_joint(parent, child, ball_joint(half_length)));
    Dock { joint, locked }
}

/// One control step of a pulling dock: a spring–damper between the two tips,
/// `F = k·d + c·v` with `d` the gap and `v` the relative tip velocity, its magnitude capped at
/// `max_force` (N), applied as an action–reaction pair at the tips; locks the dock into a
/// ball joint once the tips are within [`LOCK_DISTANCE`].
#[allow(clippy::too_many_arguments)]
pub fn pull_dock(
    world: &mut PhysicsWorld,
    dock: &mut Dock,
    parent: RigidBodyHandle,
    child: RigidBodyHandle,
    half_length: f32,
    stiffness: f32,
    damping: f32,
    max_force: f32,
) {
    if dock.locked {
        return;
    }
    let (pt, pv) = {
        let b = &world.bodies[parent];
        let p = b
            .position()
            .transform_point(Vector::new(0.0, 0.0, half_length));
        (p, b.velocity_at_point(p))
    };
    let (ct, cv) = {
        let b = &world.bodies[child];
        let p = b
            .position()
            .transform_point(Vector::new(0.0, 0.0, -half_length));
        (p, b.velocity_at_point(p))
    };
    let gap = pt - ct;
    if gap.length() <= LOCK_DISTANCE {
        dock.joint = Some(world.insert_impulse_joint(parent, child, ball_joint(half_length)));
        dock.locked = true;
        return;
    }
    let mut f = gap * stiffness + (pv - cv) * damping;
    let m = f.length();
    if m > max_force {
        f *= max_force / m;
    }
    world.bodies[child].add_force_at_point(f, ct, true);
    world.bodies[parent].add_force_at_point(-f, pt, true);
}

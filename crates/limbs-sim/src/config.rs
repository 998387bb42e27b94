//! Configuration of one arena: world physics, limbs, terrain, modifiers, task and episode.
//!
//! Every struct deserialises from TOML with defaults for missing fields and rejects
//! unknown fields, so a scenario file states only what differs from the defaults.
//! [`EnvConfig::validate`] checks every value and names the field on error.
//!
//! Units are SI throughout: metres, seconds, kilograms, newtons, newton-metres.
//! The world frame is Z up with +X the locomotion ("forward") direction.

use serde::{Deserialize, Serialize};

use crate::error::{SimError, SimResult};
use crate::terrain::TerrainConfig;
use crate::validate::{check, non_negative_at_most, positive_at_most};

/// Global physics settings of the arena.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldConfig {
    /// Gravitational acceleration in m/s², pointing along −Z. Default 9.81.
    pub gravity: f32,
    /// Coulomb friction coefficient (static and dynamic) of limbs and ground. Default 0.6.
    pub friction: f32,
    /// Control step in seconds: one `step` call advances the world by this much. Default 0.02 (50 Hz).
    pub dt: f32,
    /// Physics substeps per control step (Rapier's TGS-soft solver iterations, each of which
    /// integrates `dt / substeps`). Default 8: at 4, a trained DGN found a bounce of its
    /// star-shaped assembly that gains energy (hitting the floor at 7 m/s, leaving at
    /// 14–20 m/s, leaping 8 m); at 8 and 16 the same policy and seeds stayed under 1 m.
    pub substeps: usize,
    /// Linear velocity (m/s) above which a body counts as exploded and the episode ends
    /// with `unstable = true`. Default 100.
    pub max_linear_speed: f32,
    /// When the contacts of an unlinked pair (the child and its former parent, the child and
    /// its former siblings), off while they were docked, come back on. Default `"at_once"`
    /// (every model shipped so far was trained so).
    pub unlink_contacts: UnlinkContacts,
}

/// When the contacts between limbs that were docked come back on after an unlink.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnlinkContacts {
    /// In the step of the unlink, overlapping or not: capsules that overlap there (up to
    /// 0.2 m at the joint, `docs/calibration.md` experiment 12) are pushed apart by the solver.
    #[default]
    AtOnce,
    /// Once the two capsules no longer overlap (checked after every step), so that no
    /// contact is born inside a pair.
    OnceApart,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            gravity: 9.81,
            friction: 0.6,
            dt: 0.02,
            substeps: 8,
            max_linear_speed: 100.0,
            unlink_contacts: UnlinkContacts::AtOnce,
        }
    }
}

/// How a limb's torque enters the physics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Actuation {
    /// The paper's model: the limb applies the torque to itself, about its centre of mass,
    /// in its own frame, as if pushing against the world. Joints pass the effect on.
    #[serde(rename = "self")]
    SelfTorque,
    /// A real motor: the torque acts at the joint to the parent as an action–reaction pair
    /// (+τ on the limb, −τ on its parent). A limb without a parent has nothing to push
    /// against and its torque has no effect.
    Joint,
}

/// The frame of a limb's vector observations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorFrame {
    /// The world frame (the default; the shipped locomotion models): velocities, angular
    /// velocity and the link-target vector in world axes, the orientation as a quaternion.
    #[default]
    World,
    /// The limb's own frame (egocentric): velocity, angular velocity and the link-target
    /// vector rotated into the limb's axes, and the orientation slot holding the world's +Z
    /// (up) in the limb's axes, then 0, so that "turn your axis to vertical" is linear in the
    /// observation. Position and height grid stay in the world frame.
    Limb,
}

/// Geometry, mass and actuation of every limb.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LimbConfig {
    /// Tip-to-tip length of the capsule in metres (cylinder plus both caps). Default 1.0.
    pub length: f32,
    /// Capsule radius in metres. Default 0.1. Must be below `length / 2`.
    pub radius: f32,
    /// Mass in kg. Default 1.0.
    pub mass: f32,
    /// Torque in N·m produced by an action of 1.0 about either axis perpendicular to the limb.
    /// Default 40 (the scripted controller raises a 6-limb chain fully at 40, four limbs at 30, three at 20).
    pub max_torque: f32,
    /// Fraction of `max_torque` available about the limb's own (long) axis. Default 0.05.
    /// Together with `min_axial_inertia` this bounds spin about the axis, whose natural
    /// inertia (½·m·r² = 0.005 kg·m² by default) is too small to integrate stably at 50 Hz.
    pub axial_torque_scale: f32,
    /// Lower bound on the moment of inertia about the limb axis in kg·m². Default 0.02.
    pub min_axial_inertia: f32,
    /// No-load speed of the motor in rad/s: a torque that speeds the limb up about an axis
    /// of its frame fades linearly to zero as the limb's angular speed about that axis
    /// approaches this (a DC motor's torque–speed line; braking torque is not reduced).
    /// Default 5. This bounds the power an assembly can pour into spinning itself, which the
    /// self-torque model otherwise leaves unlimited (trained policies flung whole assemblies
    /// over the arena walls without it).
    pub motor_speed: f32,
    /// Angular speed cap in rad/s, enforced after every control step. Default 30.
    pub max_angular_speed: f32,
    /// Magnet range in limb lengths, measured from the parent end to a free child end. Default 1.33.
    pub magnet_range: f32,
    /// Most children a limb's parent end holds: its `link` action (and its link-target
    /// sensor) ignores free child ends once it has this many. 0 means any number (the
    /// paper's rule: several limbs may dock onto one parent end). Default 0. With 1 every
    /// assembly is a chain (the stand-up calibration, `docs/calibration.md`).
    pub max_children: u32,
    /// Largest force (N) of the magnet pulling a linked child end to the parent end, until
    /// the ends meet and lock into a ball joint. Default 30. Bounded so that the magnet
    /// cannot throw limbs: with a stiff joint created across the gap (or an anchor slid in
    /// over 0.5 s) trained assemblies pumped energy through link/unlink cycles and leapt
    /// tens of metres.
    pub magnet_force: f32,
    /// Magnet stiffness (N/m) below the force cap. Default 1000 (the cap is reached 3 cm out).
    pub magnet_stiffness: f32,
    /// Magnet damping (N·s/m) on the relative velocity of the two ends. Default 20.
    pub magnet_damping: f32,
    /// Range, in limb lengths, of the sensor that reports the nearest linkable child end.
    /// Default 1.33 (the magnet range: it reports what the limb could link to).
    pub link_sensor_range: f32,
    /// Spacing in metres of the 9×9 height-grid sensor (it spans 8 spacings). Default 0.25.
    pub height_grid_spacing: f32,
    /// Torque model, `"self"` (the paper) or `"joint"`. Default `"self"`.
    pub actuation: Actuation,
    /// Frame of the vector observations, `"world"` or `"limb"` ([`SensorFrame`]; the
    /// layout and size are the same). Default `"world"`. No heading in `"limb"`: a stand-up lever
    /// (docs/calibration.md, experiments 39-40).
    pub sensor_frame: SensorFrame,
}

impl Default for LimbConfig {
    fn default() -> Self {
        Self {
            length: 1.0,
            radius: 0.1,
            mass: 1.0,
            max_torque: 40.0,
            axial_torque_scale: 0.05,
            min_axial_inertia: 0.02,
            motor_speed: 5.0,
            max_angular_speed: 30.0,
            magnet_range: 1.33,
            max_children: 0,
            magnet_force: 30.0,
            magnet_stiffness: 1000.0,
            magnet_damping: 20.0,
            link_sensor_range: 1.33,
            height_grid_spacing: 0.25,
            actuation: Actuation::SelfTorque,
            sensor_frame: SensorFrame::World,
        }
    }
}

impl LimbConfig {
    /// Half the length of the capsule's inner segment (m): tip-to-tip length/2 minus radius.
    pub fn half_segment(&self) -> f32 {
        0.5 * self.length - self.radius
    }
}

/// Underwater setting: extra drag and buoyancy, applied to every limb everywhere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WaterConfig {
    /// Whether the arena is under water. Default false.
    pub enabled: bool,
    /// Linear damping coefficient (1/s) of each limb: velocity decays as exp(−c·t). Default 1.5.
    pub linear_drag: f32,
    /// Angular damping coefficient (1/s). Default 1.5.
    pub angular_drag: f32,
    /// Upward buoyant force as a fraction of each limb's weight. Default 0.3.
    pub buoyancy: f32,
}

impl Default for WaterConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            linear_drag: 1.5,
            angular_drag: 1.5,
            buoyancy: 0.3,
        }
    }
}

/// Random gusts: per limb, a Poisson process of pushes at random points of the limb.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindConfig {
    /// Whether gusts blow. Default false.
    pub enabled: bool,
    /// Mean gust onsets per second per limb (Poisson rate) while no gust acts on it. Default 0.5.
    pub rate: f32,
    /// Gust force in newtons, drawn uniformly from `[magnitude_min, magnitude_max]`. Default 2.
    pub magnitude_min: f32,
    /// Upper bound of the gust force in newtons. Default 6.
    pub magnitude_max: f32,
    /// Gust duration in seconds (rounded to whole control steps, at least one). Default 0.3.
    pub duration: f32,
    /// Largest elevation of the gust direction above or below the horizontal plane in
    /// degrees: 0 blows horizontally only, 90 draws uniformly on the sphere. Default 30.
    pub max_elevation_deg: f32,
}

impl Default for WindConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            rate: 0.5,
            magnitude_min: 2.0,
            magnitude_max: 6.0,
            duration: 0.3,
            max_elevation_deg: 30.0,
        }
    }
}

/// What the limbs are rewarded for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// Every limb gets the height (m, world Z) of the highest point of its assembly.
    Standup,
    /// Every limb gets the +X displacement (m) of its assembly's centre of mass over the step.
    Locomotion,
}

/// Initial body plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Morphology {
    /// Limbs start apart and may link and unlink (the paper's self-assembly).
    Dynamic,
    /// Limbs start linked as one straight chain (limb k+1's child end on limb k's parent
    /// end; limb 0 is the root) and `link` / `unlink` are ignored (the fixed baselines).
    Chain,
}

/// Longest episode a config may ask for (`episode.max_steps`), in control steps: 200 hours
/// of simulated time at the default 50 Hz.
pub const MAX_EPISODE_STEPS: usize = 36_000_000;

/// Episode structure: limb count, length, body plan and spawn area.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EpisodeConfig {
    /// Number of limbs. Default 6. Valid: 1..=256.
    pub num_limbs: usize,
    /// Steps after which an episode is truncated (time limit, not failure). Default 5000.
    /// Valid: 1..=[`MAX_EPISODE_STEPS`].
    pub max_steps: usize,
    /// Initial body plan. Default `dynamic`.
    pub morphology: Morphology,
    /// Spawn density: the spawn square has side `spawn_spacing · sqrt(num_limbs)` metres.
    /// Default 1.5.
    pub spawn_spacing: f32,
    /// Gap in metres between the ground and a spawned limb's lowest point. Default 0.02.
    pub spawn_clearance: f32,
    /// Probability, drawn at each reset of a `dynamic` episode, that it starts as one straight
    /// linked chain lying on the ground (the `chain` layout: limb k+1's child end docked on
    /// limb k's parent end; several chains with `chain_length`) whose limbs may then unlink
    /// and relink as usual. Default 0 (the
    /// paper: limbs start apart; no draw is made, so streams are those of a config without
    /// it). Valid: [0, 1]. A training start curriculum, lever of the calibration study: run
    /// by the training crate's `curriculum::ChainStart` ([`crate::EpisodeStart`]); an arena
    /// built without it ([`crate::PaperStart`]) refuses a value other than 0. Ignored by
    /// `chain`, which always starts linked.
    pub start_as_chain: f32,
    /// Limbs per chain when an episode starts linked (`chain`, or `start_as_chain`): 0, the
    /// default, links all limbs into one chain through the spawn centre (the paper's fixed
    /// body); k ≥ 1 links consecutive groups of k limbs (limbs 0..k, k..2k, ...; the last
    /// group shorter when k does not divide `num_limbs`) into separate chains scattered over
    /// the spawn square like single limbs, so that several fixed bodies share one arena (1:
    /// every limb alone). Valid: 0..=256.
    pub chain_length: usize,
    /// Most control steps of the scripted raise run on a chain start before the episode
    /// begins: each episode that starts as one chain (`chain`, or a `start_as_chain` draw)
    /// draws k uniformly in `0..=start_raise_steps` and begins from the chain after k steps
    /// of [`crate::controllers::UprightController`] (which stands a six-chain in about 250 steps), so the
    /// policy meets every stage of a tower being raised. Those steps are not part of the
    /// episode (no reward, no length, no observation). Default 0 (no draw, no steps: streams
    /// are those of a config without it). Valid: 0..=5000, and only with `chain_length` 0
    /// (the scripted law raises one chain). A reverse-curriculum lever of the calibration
    /// study, run like `start_as_chain` by the training crate's start curriculum.
    pub start_raise_steps: usize,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            num_limbs: 6,
            max_steps: 5000,
            morphology: Morphology::Dynamic,
            spawn_spacing: 1.5,
            spawn_clearance: 0.02,
            start_as_chain: 0.0,
            chain_length: 0,
            start_raise_steps: 0,
        }
    }
}

/// Full description of one arena: everything needed to build an [`crate::Env`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// Short name (used in logs and recordings).
    pub name: String,
    /// One-line description for `limbs scenarios`.
    pub description: String,
    /// Reward definition.
    pub task: Task,
    /// Global physics.
    pub world: WorldConfig,
    /// Limb geometry and actuation.
    pub limb: LimbConfig,
    /// Ground generator.
    pub terrain: TerrainConfig,
    /// Underwater modifier.
    pub water: WaterConfig,
    /// Wind modifier.
    pub wind: WindConfig,
    /// Episode structure.
    pub episode: EpisodeConfig,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            name: "custom".into(),
            description: String::new(),
            task: Task::Standup,
            world: WorldConfig::default(),
            limb: LimbConfig::default(),
            terrain: TerrainConfig::default(),
            water: WaterConfig::default(),
            wind: WindConfig::default(),
            episode: EpisodeConfig::default(),
        }
    }
}

impl EnvConfig {
    /// Checks every field; the error names the first invalid one and its valid range.
    pub fn validate(&self) -> SimResult<()> {
        let w = &self.world;
        check(
            w.gravity.is_finite() && (0.0..=100.0).contains(&w.gravity),
            "world.gravity",
            w.gravity,
            "a number in [0, 100] m/s²",
        )?;
        check(
            w.friction.is_finite() && (0.0..=10.0).contains(&w.friction),
            "world.friction",
            w.friction,
            "a number in [0, 10]",
        )?;
        check(
            w.dt.is_finite() && w.dt > 0.0 && w.dt <= 0.1,
            "world.dt",
            w.dt,
            "a number in (0, 0.1] seconds",
        )?;
        check(
            (1..=64).contains(&w.substeps),
            "world.substeps",
            w.substeps,
            "an integer in 1..=64",
        )?;
        positive_at_most("world.max_linear_speed", w.max_linear_speed, 1e3, "m/s")?;

        // Upper bounds keep the solver and the collision queries in the range they are
        // exact in (parry's EPA fails on metre-scale limbs next to 1e30 m ones).
        let l = &self.limb;
        check(
            l.length.is_finite() && (0.01..=100.0).contains(&l.length),
            "limb.length",
            l.length,
            "a length in [0.01, 100] m",
        )?;
        check(
            l.radius.is_finite() && l.radius >= 0.001 && l.radius < 0.5 * l.length,
            "limb.radius",
            l.radius,
            "at least 0.001 m and less than half of limb.length",
        )?;
        check(
            l.mass.is_finite() && (1e-3..=1e4).contains(&l.mass),
            "limb.mass",
            l.mass,
            "a mass in [0.001, 10000] kg",
        )?;
        non_negative_at_most("limb.max_torque", l.max_torque, 1e5, "N·m")?;
        check(
            l.axial_torque_scale.is_finite() && (0.0..=1.0).contains(&l.axial_torque_scale),
            "limb.axial_torque_scale",
            l.axial_torque_scale,
            "a number in [0, 1]",
        )?;
        non_negative_at_most("limb.min_axial_inertia", l.min_axial_inertia, 1e4, "kg·m²")?;
        positive_at_most("limb.motor_speed", l.motor_speed, 1e3, "rad/s")?;
        positive_at_most("limb.max_angular_speed", l.max_angular_speed, 1e3, "rad/s")?;
        positive_at_most("limb.magnet_range", l.magnet_range, 100.0, "limb lengths")?;
        positive_at_most("limb.magnet_force", l.magnet_force, 1e6, "N")?;
        non_negative_at_most("limb.magnet_stiffness", l.magnet_stiffness, 1e7, "N/m")?;
        non_negative_at_most("limb.magnet_damping", l.magnet_damping, 1e6, "N·s/m")?;
        non_negative_at_most(
            "limb.link_sensor_range",
            l.link_sensor_range,
            100.0,
            "limb lengths",
        )?;
        positive_at_most("limb.height_grid_spacing", l.height_grid_spacing, 10.0, "m")?;

        self.terrain.validate()?;

        let wa = &self.water;
        non_negative_at_most("water.linear_drag", wa.linear_drag, 1e3, "1/s")?;
        non_negative_at_most("water.angular_drag", wa.angular_drag, 1e3, "1/s")?;
        check(
            wa.buoyancy.is_finite() && (0.0..=1.0).contains(&wa.buoyancy),
            "water.buoyancy",
            wa.buoyancy,
            "a fraction of the weight in [0, 1]",
        )?;

        let wi = &self.wind;
        non_negative_at_most("wind.rate", wi.rate, 1e3, "gusts per second")?;
        non_negative_at_most("wind.magnitude_min", wi.magnitude_min, 1e4, "N")?;
        check(
            wi.magnitude_max.is_finite()
                && wi.magnitude_max >= wi.magnitude_min
                && wi.magnitude_max <= 1e4,
            "wind.magnitude_max",
            wi.magnitude_max,
            "a force in [wind.magnitude_min, 10000] N",
        )?;
        positive_at_most("wind.duration", wi.duration, 1e4, "s")?;
        check(
            wi.max_elevation_deg.is_finite() && (0.0..=90.0).contains(&wi.max_elevation_deg),
            "wind.max_elevation_deg",
            wi.max_elevation_deg,
            "an angle in [0, 90] degrees",
        )?;

        let e = &self.episode;
        check(
            (1..=256).contains(&e.num_limbs),
            "episode.num_limbs",
            e.num_limbs,
            "an integer in 1..=256",
        )?;
        check(
            (1..=MAX_EPISODE_STEPS).contains(&e.max_steps),
            "episode.max_steps",
            e.max_steps,
            &format!("an integer in 1..={MAX_EPISODE_STEPS}"),
        )?;
        positive_at_most("episode.spawn_spacing", e.spawn_spacing, 100.0, "m")?;
        non_negative_at_most("episode.spawn_clearance", e.spawn_clearance, 100.0, "m")?;
        non_negative_at_most(
            "episode.start_as_chain",
            e.start_as_chain,
            1.0,
            "(a probability)",
        )?;
        check(
            e.chain_length <= 256,
            "episode.chain_length",
            e.chain_length,
            "an integer in 0..=256 (0: one chain of all limbs)",
        )?;
        check(
            e.start_raise_steps <= 5000,
            "episode.start_raise_steps",
            e.start_raise_steps,
            "an integer in 0..=5000",
        )?;
        check(
            e.start_raise_steps == 0 || e.chain_length == 0,
            "episode.start_raise_steps",
            e.start_raise_steps,
            "0 when episode.chain_length is not 0 (the scripted law raises one chain)",
        )?;
        Ok(())
    }

    /// Parses a TOML document into a config (defaults fill missing fields) and validates it.
    /// An empty document (nothing but comments and blank lines) is an error: a scenario
    /// names at least one setting (a truncated or wrong file must not run on defaults).
    pub fn from_toml_str(text: &str, source_name: &str) -> SimResult<Self> {
        let parse_err = |message: String| SimError::ScenarioParse {
            source_name: source_name.to_string(),
            message,
        };
        if is_empty_toml(text) {
            return Err(parse_err(
                "the document is empty; a scenario names at least one setting (`limbs scenarios --show standup` prints a whole one)".into(),
            ));
        }
        let cfg: EnvConfig = toml::from_str(text).map_err(|e| parse_err(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Serialises the config (every field, defaults included) as TOML.
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).expect("EnvConfig always serialises")
    }

    /// Applies `key=value` overrides with dotted keys (`limb.max_torque=10`,
    /// `episode.num_limbs=12`, `terrain.kind="flat"`); values are TOML literals, and a bare
    /// word that is not one is taken as a string. Validates the result.
    pub fn with_overrides(&self, overrides: &[String]) -> SimResult<Self> {
        let mut doc = toml::Value::try_from(self).expect("EnvConfig always serialises");
        for item in overrides {
            let (key, value) = parse_override(item).map_err(|message| SimError::Override {
                key: item.clone(),
                message,
            })?;
            set_dotted(&mut doc, key, value).map_err(|message| SimError::Override {
                key: key.to_string(),
                message,
            })?;
        }
        let cfg: EnvConfig = doc
            .try_into()
            .map_err(|e: toml::de::Error| SimError::Override {
                key: overrides.join(" "),
                message: e.to_string(),
            })?;
        cfg.validate()?;
        Ok(cfg)
    }
}

/// Whether a TOML document sets nothing: every line blank or a comment. (Any other line is
/// a key, a table header or a syntax error, which the parser reports.)
pub fn is_empty_toml(text: &str) -> bool {
    text.lines().all(|l| {
        let l = l.trim();
        l.is_empty() || l.starts_with('#')
    })
}

/// Splits one `KEY=VALUE` override into its dotted key and its value
/// ([`parse_toml_literal`]). An override is one line: a line break or another control
/// character anywhere in it is an error (it would smuggle a second setting past the
/// parser), and so are a missing `=` and an empty key.
pub fn parse_override(item: &str) -> Result<(&str, toml::Value), String> {
    if let Some(c) = item.chars().find(|c| c.is_control()) {
        return Err(format!(
            "an override is one KEY=VALUE on one line; it holds the control character {c:?} (pass each setting as its own --set)"
        ));
    }
    let (key, raw) = item
        .split_once('=')
        .ok_or_else(|| "expected KEY=VALUE".to_string())?;
    let key = key.trim();
    if key.is_empty() {
        return Err("expected KEY=VALUE; the key is empty".into());
    }
    Ok((key, parse_toml_literal(raw.trim())))
}

/// Parses a TOML literal (`1.5`, `true`, `"x"`, `[1, 2]`); falls back to a plain string
/// (also when the text would be more than one TOML value).
pub fn parse_toml_literal(raw: &str) -> toml::Value {
    let wrapped = format!("v = {raw}");
    match toml::from_str::<toml::Table>(&wrapped) {
        Ok(mut t) if t.len() == 1 => t.remove("v").unwrap_or(toml::Value::String(raw.into())),
        _ => toml::Value::String(raw.to_string()),
    }
}

/// Sets `a.b.c = value` inside a TOML value tree; every parent must already exist.
pub fn set_dotted(doc: &mut toml::Value, key: &str, value: toml::Value) -> Result<(), String> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().ok_or("empty key")?;
    let mut node = doc;
    for p in parts {
        node = node.get_mut(p).ok_or_else(|| format!("no section `{p}`"))?;
    }
    let table = node
        .as_table_mut()
        .ok_or_else(|| "parent is not a table".to_string())?;
    if !table.contains_key(last) {
        // Allow new keys only inside tagged enums (e.g. terrain parameters); serde then
        // rejects names that do not exist, with its own message.
        if !table.contains_key("kind") {
            return Err(format!("unknown field `{last}`"));
        }
    }
    // Keep the type of an existing float when an integer literal is given.
    let value = match (table.get(last), value) {
        (Some(toml::Value::Float(_)), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
        (_, v) => v,
    };
    table.insert(last.to_string(), value);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        EnvConfig::default().validate().unwrap();
    }

    #[test]
    fn zero_limbs_names_the_field() {
        let mut c = EnvConfig::default();
        c.episode.num_limbs = 0;
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("episode.num_limbs") && e.contains("1..=256"),
            "{e}"
        );
    }

    #[test]
    fn negative_radius_names_the_field() {
        let mut c = EnvConfig::default();
        c.limb.radius = -0.1;
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("limb.radius") && e.contains("at least 0.001 m"),
            "{e}"
        );
    }

    #[test]
    fn overrides_apply_and_validate() {
        let c = EnvConfig::default()
            .with_overrides(&["limb.max_torque=7".into(), "episode.num_limbs=12".into()])
            .unwrap();
        assert_eq!(c.limb.max_torque, 7.0);
        assert_eq!(c.episode.num_limbs, 12);
        let e = EnvConfig::default()
            .with_overrides(&["limb.radius=-1".into()])
            .unwrap_err();
        assert!(e.to_string().contains("limb.radius"));
        let e = EnvConfig::default()
            .with_overrides(&["limb.colour=3".into()])
            .unwrap_err();
        assert!(e.to_string().contains("colour"), "{e}");
    }

    #[test]
    fn unknown_toml_field_is_rejected() {
        let e = EnvConfig::from_toml_str("[limb]\nlenght = 2.0\n", "test").unwrap_err();
        assert!(e.to_string().contains("lenght"), "{e}");
    }

    #[test]
    fn sizes_beyond_what_the_solver_handles_are_rejected_with_their_range() {
        let base = EnvConfig::default();
        for (set, field, range) in [
            ("limb.length=1e30", "limb.length", "[0.01, 100] m"),
            ("limb.mass=1e9", "limb.mass", "10000"),
            ("limb.max_torque=1e12", "limb.max_torque", "N·m"),
            ("terrain.tiles_x=2000", "terrain.tiles_x", "250000 tiles"),
            (
                "episode.max_steps=100000000",
                "episode.max_steps",
                "36000000",
            ),
        ] {
            let over = if set.starts_with("terrain") {
                vec![set.to_string(), "terrain.tiles_y=2000".into()]
            } else {
                vec![set.to_string()]
            };
            let e = base.with_overrides(&over).unwrap_err().to_string();
            assert!(e.contains(field) && e.contains(range), "{set}: {e}");
        }
    }

    #[test]
    fn an_empty_scenario_and_parameters_of_a_flat_ground_are_errors() {
        let e = EnvConfig::from_toml_str("# nothing\n\n", "empty.toml").unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
        let e = EnvConfig::from_toml_str(
            "[terrain.generator]\nkind = \"flat\"\nmax_height = 0.3\n",
            "flat.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("max_height"), "{e}");
        // Flat still reads and writes as before.
        let flat = EnvConfig::from_toml_str("[terrain.generator]\nkind = \"flat\"\n", "flat.toml")
            .unwrap();
        assert!(flat.to_toml_string().contains("kind = \"flat\""));
    }
}

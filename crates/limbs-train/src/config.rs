//! Training configuration: the arena, the policy and PPO, all in one TOML file.
//!
//! Defaults are the paper's settings where it gives them (learning rate 3e-4, RMSProp,
//! discount 0.995, GAE 0.95, entropy 0.01, 2048 env steps per update) and the PyTorch PPO it
//! built on (ikostrikov/pytorch-a2c-ppo-acktr) elsewhere: clip 0.2, 4 epochs, 32 minibatches,
//! value coefficient 0.5, clipped value loss, gradient clipping 0.5, RMSProp α 0.99 and
//! ε 1e-5, linear learning-rate decay, observation normalisation and return-based reward scaling.

use limbs_policy::{Method, PolicyConfig};
use limbs_sim::EnvConfig;
use serde::{Deserialize, Serialize};

use crate::TrainError;

/// How advantages are formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdvantageMode {
    /// Each limb has its own value, return and advantage (its reward is its assembly's):
    /// the sum over limbs of Eq. 1 is optimised term by term. Each limb's ratio is its own.
    PerLimb,
    /// Algorithm 2: one advantage per environment step from the summed reward and the summed
    /// limb values; the ratio is that of the joint action (product over limbs).
    Joint,
}

/// PPO hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// RMSProp learning rate. Default 3e-4 (the paper).
    pub lr: f64,
    /// Decay the learning rate linearly to 0 over the run. Default true.
    pub lr_decay: bool,
    /// RMSProp smoothing constant α. Default 0.99.
    pub rmsprop_alpha: f32,
    /// RMSProp ε. Default 1e-5.
    pub rmsprop_eps: f32,
    /// Discount γ. Default 0.995 (the paper).
    pub gamma: f64,
    /// GAE λ. Default 0.95 (the paper).
    pub gae_lambda: f64,
    /// Entropy coefficient. Default 0.01 (the paper).
    pub ent_coef: f64,
    /// Decay the entropy coefficient linearly to 0 over the run, as `lr_decay` does the
    /// learning rate (update k of K uses `ent_coef · (1 − (k−1)/K)`). Default false (the
    /// paper's constant coefficient; every shipped run).
    pub ent_coef_decay: bool,
    /// Value-loss coefficient. Default 0.5.
    pub vf_coef: f64,
    /// Surrogate clip ε. Default 0.2.
    pub clip: f64,
    /// Clip the value update around the old value by `clip` too. Default true.
    pub clip_value: bool,
    /// Optimisation epochs per update. Default 4. Valid: 1..=1000.
    pub epochs: usize,
    /// Minibatches per epoch. Default 32.
    pub minibatches: usize,
    /// Gradient norm limit (per parameter tensor, burn's `GradientClipping::Norm`). Default 0.5.
    pub max_grad_norm: f32,
    /// Env steps (summed over environments) per update. Default 2048 (the paper). Valid:
    /// 1..=2^20 ([`MAX_STEPS_PER_UPDATE`]).
    pub steps_per_update: usize,
    /// Advantage formation. Default `per_limb`.
    pub advantages: AdvantageMode,
    /// Normalise advantages over the whole batch. Default true.
    pub normalize_advantages: bool,
    /// Divide rewards by the running std of the discounted return. Default true.
    pub scale_rewards: bool,
    /// Upper bound on the torque log-standard-deviations (`policy.log_std`, natural log of
    /// the std in units of the torque limit), enforced after every optimiser step. Actions
    /// are clamped to [−1, 1] in the arena, so beyond about 1 a wider Gaussian costs the
    /// return nothing while the entropy bonus keeps paying for it, and without a bound the
    /// std grows without limit (the shipped stand-up DGNs end at 17-140 on the bending axes).
    /// Default `inf` (no bound: the configs of every shipped run). Valid: [−10, 5] or `inf`.
    /// (JSON, as in a checkpoint's metadata, writes `inf` as `null`, read back as `inf`.)
    #[serde(deserialize_with = "f32_or_inf_if_null")]
    pub max_log_std: f32,
}

/// Reads an `f32`, taking `null` (how `serde_json` writes a non-finite float) for `inf`.
fn f32_or_inf_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
    Ok(Option::<f32>::deserialize(d)?.unwrap_or(f32::INFINITY))
}

impl PpoConfig {
    /// The learning rate and the hyper-parameters of update `update` (1-based) of
    /// `num_updates`: with `lr_decay` the rate, with `ent_coef_decay` the entropy
    /// coefficient, falls linearly from its value at the first update towards 0 after the
    /// last (`1 - (update - 1) / num_updates` of it).
    pub fn scheduled(&self, update: usize, num_updates: usize) -> (f64, PpoConfig) {
        let frac = 1.0 - (update - 1) as f64 / num_updates as f64;
        let lr = if self.lr_decay {
            self.lr * frac
        } else {
            self.lr
        };
        let mut at = self.clone();
        if self.ent_coef_decay {
            at.ent_coef = self.ent_coef * frac;
        }
        (lr, at)
    }
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            lr: 3e-4,
            lr_decay: true,
            rmsprop_alpha: 0.99,
            rmsprop_eps: 1e-5,
            gamma: 0.995,
            gae_lambda: 0.95,
            ent_coef: 0.01,
            ent_coef_decay: false,
            vf_coef: 0.5,
            clip: 0.2,
            clip_value: true,
            epochs: 4,
            minibatches: 32,
            max_grad_norm: 0.5,
            steps_per_update: 2048,
            advantages: AdvantageMode::PerLimb,
            normalize_advantages: true,
            scale_rewards: true,
            max_log_std: f32::INFINITY,
        }
    }
}

/// The arena to train in: a scenario plus overrides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvSection {
    /// Shipped scenario name or TOML path. Default `standup`.
    pub scenario: String,
    /// `KEY=VALUE` overrides of the scenario (e.g. `world.friction=0.8`); the body
    /// (`episode.morphology`) comes with the method and cannot be set here.
    pub overrides: Vec<String>,
    /// Arenas stepped together. Default 16. Valid: 1..=10,000, at most `ppo.steps_per_update`.
    pub num_envs: usize,
    /// Threads stepping them (and sharding the update). Default 1. Valid: 1..=256.
    pub threads: usize,
}

impl Default for EnvSection {
    fn default() -> Self {
        Self {
            scenario: "standup".into(),
            overrides: Vec::new(),
            num_envs: 16,
            threads: 1,
        }
    }
}

/// Periodic evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalSection {
    /// Evaluate every this many updates (0: only at the end). Default 10.
    pub every_updates: usize,
    /// Episodes per evaluation. Default 8. Valid: 1..=10,000 (stepped together).
    pub episodes: usize,
    /// Steps per evaluation episode (the paper's test length). Default 1200. Valid:
    /// 1..=36,000,000 (`limbs_sim::config::MAX_EPISODE_STEPS`).
    pub steps: usize,
    /// Act with the mean torque and thresholded link decisions. Default false: sample, as
    /// during training.
    pub deterministic: bool,
    /// Scenario overrides (`KEY=VALUE`, as `env.overrides`) applied on top of the training
    /// arena for the periodic evaluations (and so for the pick of `best.safetensors`) and,
    /// on top of each test scenario, when the model is tested (`limbs eval`, `limbs record`,
    /// `limbs suite`): e.g. `episode.start_as_chain=0` scores a run that trains on mixed
    /// starts from the paper's start (limbs apart). Training never sees them. They may not
    /// change the body or the limb count. Default none: evaluate in the training arena.
    pub overrides: Vec<String>,
}

impl Default for EvalSection {
    fn default() -> Self {
        Self {
            every_updates: 10,
            episodes: 8,
            steps: 1200,
            deterministic: false,
            overrides: Vec::new(),
        }
    }
}

/// A whole training run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TrainConfigFile")]
pub struct TrainConfig {
    /// Run name: the run folder is `runs/<name>`. Default `standup-dgn`.
    pub name: String,
    /// Master seed (environments, initialisation, sampling). Default 0.
    pub seed: u64,
    /// Total env steps. Default 200,000.
    pub total_steps: usize,
    /// Write a checkpoint every this many updates (and at the end). Default 10.
    pub checkpoint_every: usize,
    /// The method: network kind and body (`dgn`, `monolithic-fixed`, ...). Default `dgn`.
    pub method: Method,
    /// The arena.
    pub env: EnvSection,
    /// The policy's architecture.
    pub policy: PolicyConfig,
    /// PPO.
    pub ppo: PpoConfig,
    /// Evaluation.
    pub eval: EvalSection,
}

/// A training config as written in a file: [`TrainConfig`] with the method optional, so
/// that configs written before methods existed (`[policy] kind = ...` and the body as an
/// `episode.morphology=chain` override) still read, their method inferred from those.
#[derive(Deserialize)]
#[serde(default, deny_unknown_fields)]
struct TrainConfigFile {
    name: String,
    seed: u64,
    total_steps: usize,
    checkpoint_every: usize,
    method: Option<Method>,
    env: EnvSection,
    policy: PolicyConfig,
    ppo: PpoConfig,
    eval: EvalSection,
}

impl Default for TrainConfigFile {
    fn default() -> Self {
        let d = TrainConfig::default();
        Self {
            name: d.name,
            seed: d.seed,
            total_steps: d.total_steps,
            checkpoint_every: d.checkpoint_every,
            method: None,
            env: d.env,
            policy: d.policy,
            ppo: d.ppo,
            eval: d.eval,
        }
    }
}

/// The value of an `episode.morphology=VALUE` override, `None` for other keys.
fn morphology_override(item: &str) -> Option<String> {
    let (key, value) = item.split_once('=')?;
    (key.trim() == "episode.morphology").then(|| value.trim().trim_matches('"').to_string())
}

impl TryFrom<TrainConfigFile> for TrainConfig {
    type Error = TrainError;

    fn try_from(f: TrainConfigFile) -> Result<Self, TrainError> {
        let mut env = f.env;
        let mut policy = f.policy;
        let bodies: Vec<String> = env
            .overrides
            .iter()
            .filter_map(|o| morphology_override(o))
            .collect();
        let method = match (f.method, policy.legacy_kind.take()) {
            (Some(_), Some(kind)) => {
                return Err(bad(
                    "policy.kind",
                    kind.name(),
                    "absent: the network comes with `method` (e.g. method = \"monolithic-fixed\")",
                ))
            }
            (Some(_), None) if !bodies.is_empty() => {
                return Err(bad(
                    "env.overrides",
                    format!("{:?}", env.overrides),
                    "no `episode.morphology`: the body comes with `method` (`dgn-static`, `monolithic-fixed`: a fixed chain)",
                ))
            }
            (Some(m), None) => m,
            // Written before methods: the network kind and the body override name the method.
            (None, kind) => {
                let chain = bodies.last().is_some_and(|v| v == "chain");
                env.overrides.retain(|o| morphology_override(o).is_none());
                Method::from_legacy(kind.unwrap_or(limbs_policy::PolicyKind::Dgn), chain)?
            }
        };
        Ok(Self {
            name: f.name,
            seed: f.seed,
            total_steps: f.total_steps,
            checkpoint_every: f.checkpoint_every,
            method,
            env,
            policy,
            ppo: f.ppo,
            eval: f.eval,
        })
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            name: "standup-dgn".into(),
            seed: 0,
            total_steps: 200_000,
            checkpoint_every: 10,
            method: Method::Dgn,
            env: EnvSection::default(),
            policy: PolicyConfig::default(),
            ppo: PpoConfig::default(),
            eval: EvalSection::default(),
        }
    }
}

fn bad(field: &str, value: impl std::fmt::Display, expected: &str) -> TrainError {
    TrainError::InvalidConfig {
        field: field.into(),
        value: value.to_string(),
        expected: expected.into(),
    }
}

/// The validation style of every config (as in `limbs-sim`): `Ok` when `ok`, else the
/// error naming `field`, its `value` and the `expected` range.
fn check(
    ok: bool,
    field: &str,
    value: impl std::fmt::Display,
    expected: &str,
) -> Result<(), TrainError> {
    if ok {
        Ok(())
    } else {
        Err(bad(field, value, expected))
    }
}

/// The most env steps one update may collect (`ppo.steps_per_update`): the rollout is held
/// in memory, about 2 KB per env step with six limbs (the paper collects 2,048).
pub const MAX_STEPS_PER_UPDATE: usize = 1 << 20;

/// The most optimisation epochs per update (`ppo.epochs`).
pub const MAX_EPOCHS: usize = 1000;

impl TrainConfig {
    /// Checks every field; the error names the field and its valid range.
    pub fn validate(&self) -> Result<(), TrainError> {
        let plain = |c: char| c.is_ascii_alphanumeric() || "._-".contains(c);
        check(
            !self.name.is_empty()
                && self.name.len() <= 128
                && self.name.chars().all(plain)
                && !self.name.starts_with('.'),
            "name",
            format!("{:?}", self.name),
            "a folder name of 1 to 128 letters, digits, '.', '_' or '-', not starting with '.' (the run folder is <runs-dir>/<name>)",
        )?;
        let p = &self.ppo;
        check(
            p.lr.is_finite() && p.lr > 0.0 && p.lr < 1.0,
            "ppo.lr",
            p.lr,
            "a number in (0, 1)",
        )?;
        check(
            p.rmsprop_alpha.is_finite() && (0.0..1.0).contains(&p.rmsprop_alpha),
            "ppo.rmsprop_alpha",
            p.rmsprop_alpha,
            "a number in [0, 1)",
        )?;
        check(
            p.rmsprop_eps.is_finite() && p.rmsprop_eps > 0.0 && p.rmsprop_eps <= 1.0,
            "ppo.rmsprop_eps",
            p.rmsprop_eps,
            "a number in (0, 1]",
        )?;
        for (f, v) in [("ppo.gamma", p.gamma), ("ppo.gae_lambda", p.gae_lambda)] {
            check(
                v.is_finite() && (0.0..=1.0).contains(&v),
                f,
                v,
                "a number in [0, 1]",
            )?;
        }
        for (f, v) in [
            ("ppo.ent_coef", p.ent_coef),
            ("ppo.vf_coef", p.vf_coef),
            ("ppo.clip", p.clip),
        ] {
            check(v.is_finite() && v >= 0.0, f, v, "a finite number >= 0")?;
        }
        let m = p.max_log_std;
        check(
            m == f32::INFINITY || (-10.0..=5.0).contains(&m),
            "ppo.max_log_std",
            m,
            "a number in [-10, 5] (natural log of a std in torque limits), or inf (no bound)",
        )?;
        check(
            self.policy.init_log_std <= m,
            "policy.init_log_std",
            self.policy.init_log_std,
            &format!("at most ppo.max_log_std = {m}"),
        )?;
        check(
            (1..=MAX_EPOCHS).contains(&p.epochs),
            "ppo.epochs",
            p.epochs,
            &format!("an integer in 1..={MAX_EPOCHS}"),
        )?;
        check(
            (1..=MAX_STEPS_PER_UPDATE).contains(&p.steps_per_update),
            "ppo.steps_per_update",
            p.steps_per_update,
            &format!("an integer in 1..={MAX_STEPS_PER_UPDATE} (a rollout is held in memory)"),
        )?;
        let steps_per_env = p.steps_per_update / self.env.num_envs.max(1);
        check(
            (1..=limbs_sim::vec_env::MAX_ENVS).contains(&self.env.num_envs) && steps_per_env >= 1,
            "env.num_envs",
            self.env.num_envs,
            &format!(
                "an integer in 1..={}, at most ppo.steps_per_update",
                limbs_sim::vec_env::MAX_ENVS
            ),
        )?;
        check(
            (1..=steps_per_env * self.env.num_envs).contains(&p.minibatches),
            "ppo.minibatches",
            p.minibatches,
            "an integer in 1..=ppo.steps_per_update",
        )?;
        check(
            p.max_grad_norm.is_finite() && p.max_grad_norm > 0.0,
            "ppo.max_grad_norm",
            p.max_grad_norm,
            "a number > 0",
        )?;
        check(
            (1..=limbs_sim::vec_env::MAX_THREADS).contains(&self.env.threads),
            "env.threads",
            self.env.threads,
            &format!("an integer in 1..={}", limbs_sim::vec_env::MAX_THREADS),
        )?;
        check(
            self.total_steps >= p.steps_per_update,
            "total_steps",
            self.total_steps,
            "at least ppo.steps_per_update",
        )?;
        let max_episodes = limbs_sim::evaluation::MAX_EVAL_EPISODES;
        check(
            (1..=max_episodes).contains(&self.eval.episodes),
            "eval.episodes",
            self.eval.episodes,
            &format!("an integer in 1..={max_episodes}"),
        )?;
        let max_steps = limbs_sim::config::MAX_EPISODE_STEPS;
        check(
            (1..=max_steps).contains(&self.eval.steps),
            "eval.steps",
            self.eval.steps,
            &format!("an integer in 1..={max_steps} (steps per evaluation episode)"),
        )?;
        self.policy.validate().map_err(TrainError::from)?;
        Ok(())
    }

    /// Parses a TOML config (missing fields take their defaults) and validates it.
    /// An empty document is an error (a truncated or wrong file must not train on defaults).
    pub fn from_toml_str(text: &str, source: &str) -> Result<Self, TrainError> {
        let parse_err = |message: String| TrainError::Parse {
            source_name: source.into(),
            message,
        };
        if limbs_sim::config::is_empty_toml(text) {
            return Err(parse_err(
                "the document is empty; a training config names at least one setting (see configs/)".into(),
            ));
        }
        let cfg: TrainConfig = toml::from_str(text).map_err(|e| parse_err(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Reads and parses a training config file ([`TrainConfig::from_toml_str`]) within
    /// [`limbs_sim::files::MAX_CONFIG_BYTES`]; the error names the file.
    pub fn from_toml_file(path: &std::path::Path) -> Result<Self, TrainError> {
        let text = crate::read_config_text(path).map_err(|e| crate::io_err(path, e))?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Applies dotted `KEY=VALUE` overrides (`ppo.lr=1e-4`, `env.scenario=locomotion`).
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Self, TrainError> {
        let mut doc = toml::Value::try_from(self).expect("serialisable");
        for item in overrides {
            let (key, value) = limbs_sim::config::parse_override(item).map_err(|message| {
                TrainError::Override {
                    key: item.clone(),
                    message,
                }
            })?;
            limbs_sim::config::set_dotted(&mut doc, key, value).map_err(|message| {
                TrainError::Override {
                    key: key.into(),
                    message,
                }
            })?;
        }
        let cfg: TrainConfig =
            doc.try_into()
                .map_err(|e: toml::de::Error| TrainError::Override {
                    key: overrides.join(" "),
                    message: e.to_string(),
                })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The arena this run trains in: its scenario as [`TrainConfig::scenario_config`] builds it.
    pub fn env_config(&self) -> Result<EnvConfig, TrainError> {
        self.scenario_config(&self.env.scenario)
    }

    /// Scenario `name` (shipped name or TOML path) as this run's limbs meet it: the run's
    /// scenario overrides (`env.overrides`), then its method's body.
    pub fn scenario_config(&self, name: &str) -> Result<EnvConfig, TrainError> {
        let mut env = limbs_sim::scenario::load(name)?.with_overrides(&self.env.overrides)?;
        self.method.apply_body(&mut env);
        Ok(env)
    }

    /// The arena of the periodic evaluations: `training` (the run's arena, body included)
    /// with `eval.overrides` on top. An override that does not apply, or one that changes
    /// the body (`episode.morphology`) or the limb count, is an error naming `eval.overrides`.
    pub fn eval_env_config(&self, training: &EnvConfig) -> Result<EnvConfig, TrainError> {
        if self.eval.overrides.is_empty() {
            return Ok(training.clone());
        }
        let shown = format!("{:?}", self.eval.overrides);
        let env = training.with_overrides(&self.eval.overrides).map_err(|e| {
            bad(
                "eval.overrides",
                &shown,
                &format!("overrides of the training arena's settings ({e})"),
            )
        })?;
        if env.episode.morphology != training.episode.morphology
            || env.episode.num_limbs != training.episode.num_limbs
        {
            return Err(bad(
                "eval.overrides",
                &shown,
                "overrides that keep the training arena's body (episode.morphology) and limb count (episode.num_limbs)",
            ));
        }
        Ok(env)
    }

    /// The resolved config as TOML.
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).expect("serialisable")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values whose work would come after a run folder is claimed (an update's rollout, the
    /// evaluations, the threads) are refused by the config itself, naming the field.
    #[test]
    fn sizes_a_run_uses_later_are_bounded_with_the_config() {
        for (set, field) in [
            ("ppo.steps_per_update=2000000", "ppo.steps_per_update"),
            ("env.num_envs=20000", "env.num_envs"),
            ("env.threads=2000", "env.threads"),
            ("ppo.epochs=100000", "ppo.epochs"),
            ("eval.episodes=1000000000", "eval.episodes"),
            ("eval.steps=36000001", "eval.steps"),
        ] {
            let e = TrainConfig::default()
                .with_overrides(&[set.to_string(), "total_steps=100000000".into()])
                .unwrap_err()
                .to_string();
            assert!(e.contains(field) && e.contains("1..="), "{set}: {e}");
        }
        TrainConfig::default()
            .with_overrides(&["eval.steps=36000000".into(), "env.threads=256".into()])
            .unwrap();
    }
}

//! The `limbs` command line as a library: [`main_with_args`] parses a command line and runs
//! it, turning the library crates' typed errors into messages. The `limbs` binary and the
//! Python package's `limbs` command (`python/limbs/_cli.py`, through `limbs._limbs.cli_main`)
//! are both this function, so the two are the same program.
//!
//! [`Shipped`] says where names that are not paths are looked up: `--model standup/dgn/seed0`
//! and `train --config standup/dgn` resolve against the models and training configs the
//! Python package carries.

mod bench;
mod episodes;
mod suite;
pub mod training;
pub mod viewing;

pub use episodes::{evaluate_model, record_model, ModelEvaluation};

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};

/// Self-assembling limbs: simulate, record, evaluate and benchmark.
#[derive(Parser, Debug)]
#[command(name = "limbs", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Parser of a whole-number option in `min..=max`: clap refuses anything else with a message
/// naming the option and the range, before any work starts.
pub fn count_in(min: usize, max: usize) -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::<usize>::new().range(min as u64..=max as u64)
}

/// Episodes one evaluation may run (`limbs_sim::evaluation::MAX_EVAL_EPISODES`).
pub const MAX_EPISODES: usize = limbs_sim::evaluation::MAX_EVAL_EPISODES;
/// Steps one episode may last (`limbs_sim::config::MAX_EPISODE_STEPS`).
pub const MAX_STEPS: usize = limbs_sim::config::MAX_EPISODE_STEPS;
/// Steps one recording may hold (`limbs_sim::record::MAX_FRAMES` frames).
pub const MAX_RECORDED_STEPS: usize = limbs_sim::record::MAX_FRAMES - 1;

/// Hand-written policies available without a trained model.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum PolicyName {
    /// Uniform random torques, link with p = 0.1 and unlink with p = 0.02 per step.
    Random,
    /// PD law raising every limb upright, top of a chain first (never links).
    Scripted,
}

impl PolicyName {
    /// The name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            PolicyName::Random => "random",
            PolicyName::Scripted => "scripted",
        }
    }
}

/// Scenario selection shared by the subcommands.
#[derive(clap::Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// Shipped scenario name (see `limbs scenarios`) or path to a TOML file. Default: with
    /// `--model`, the scenario the model was trained on; else `standup`.
    #[arg(long)]
    scenario: Option<String>,
    /// Config overrides, `KEY=VALUE` with dotted keys, e.g. `--set episode.morphology=chain`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

impl ScenarioArgs {
    /// The scenario a hand-written policy acts in when `--scenario` is not given.
    const DEFAULT: &'static str = "standup";

    fn load(&self) -> Result<limbs_sim::EnvConfig> {
        let cfg = limbs_sim::scenario::load(self.scenario.as_deref().unwrap_or(Self::DEFAULT))?;
        Ok(cfg.with_overrides(&self.overrides)?)
    }
}

#[derive(Subcommand, Debug)]
enum Command {
    /// List the shipped scenarios.
    Scenarios {
        /// Print the resolved TOML of this scenario instead of the list.
        #[arg(long)]
        show: Option<String>,
    },
    /// Record one episode to JSON (gzipped if the path ends in .gz).
    Record {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// A run folder or checkpoint of a trained model (instead of --policy); its training
        /// overrides apply to the scenario before any --set.
        #[arg(long)]
        model: Option<String>,
        /// Hand-written policy that acts when no --model is given.
        #[arg(long, value_enum, default_value = "random")]
        policy: PolicyName,
        /// With --model: act with mean torques and thresholded link decisions (as `limbs
        /// suite` and `limbs eval --deterministic` do) instead of sampling.
        #[arg(long)]
        deterministic: bool,
        /// Episode seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Steps to record (the episode may end earlier).
        #[arg(long, default_value_t = 1200, value_parser = count_in(1, MAX_RECORDED_STEPS))]
        steps: usize,
        /// Output path (.json, .json.gz, or .html for a replay page only).
        #[arg(long, default_value = "episode.json")]
        out: String,
        /// Also write a self-contained 3D replay page here (.html).
        #[arg(long)]
        html: Option<String>,
    },
    /// Train a policy with PPO (no arguments: a short stand-up demo).
    Train(training::TrainArgs),
    /// Evaluate a trained model or a hand-written policy: mean ± std of the score.
    Eval {
        #[command(flatten)]
        scenario: ScenarioArgs,
        /// A run folder or checkpoint file of a trained model (instead of --policy); its
        /// training overrides apply to the scenario before any --set.
        #[arg(long)]
        model: Option<String>,
        /// Hand-written policy that acts when no --model is given.
        #[arg(long, value_enum, default_value = "scripted")]
        policy: PolicyName,
        /// With --model: act with mean torques and thresholded link decisions.
        #[arg(long)]
        deterministic: bool,
        /// Number of episodes (stepped together, one arena each).
        #[arg(long, default_value_t = 10, value_parser = count_in(1, MAX_EPISODES))]
        episodes: usize,
        /// Steps per episode (the paper's test length is 1200).
        #[arg(long, default_value_t = 1200, value_parser = count_in(1, MAX_STEPS))]
        steps: usize,
        /// Seed of the batch of episodes (episode k: its own arena stream, as in the suite).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Also write the result as JSON here.
        #[arg(long)]
        out: Option<String>,
        /// With --model: also record one episode (seed --seed) here: .json, .json.gz or .html.
        #[arg(long)]
        record: Option<String>,
    },
    /// Turn a recorded episode into a self-contained 3D replay page (three.js, no network).
    Replay {
        /// The recorded episode (.json or .json.gz).
        episode: String,
        /// Output HTML file.
        #[arg(long, default_value = "episode.html")]
        out: String,
    },
    /// Training curves of every run under a models tree (<task>/<method>/seed<k>/): one panel
    /// per task, mean over seeds with a shaded band; writes training-curves.{png,svg,csv},
    /// the morphology distribution over training (assembly-sizes-training.*) and the
    /// appendix's monolithic score against chain length from limb-count/ (limb-count.*).
    Plot {
        /// Root of the models tree.
        #[arg(long, default_value = "models")]
        models: String,
        /// Output folder.
        #[arg(long, default_value = "results")]
        out: String,
    },
    /// The paper's Tables 1 and 2: every (model, scenario) pair of a models tree, evaluated
    /// and written as Markdown, CSV and JSON.
    Suite(suite::SuiteArgs),
    /// Render a recorded episode to a GIF, PNG or MP4 with the deterministic software renderer.
    Render(viewing::RenderArgs),
    /// Measure simulation throughput (single thread and batch scaling).
    Bench(bench::BenchArgs),
}

/// Restores the default action of SIGPIPE, as every Unix filter has: `limbs scenarios |
/// head` ends quietly when `head` closes the pipe (Rust ignores the signal, so printing to a
/// closed pipe would panic). For a process that is the command and nothing else: the binary
/// calls it first thing in `main`.
pub fn quiet_on_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: SIG_DFL is a valid disposition for SIGPIPE, and `signal` only replaces the
    // process's disposition.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Where the command finds what is named instead of given as a path: the models and training
/// configs a distribution ships (the Python package's `limbs/models` and `limbs/configs`).
/// A path that exists always wins; [`Shipped::default`] (the binary's) has neither folder.
#[derive(Debug, Clone, Default)]
pub struct Shipped {
    /// Root of a models tree (`<task>/<method>/seed<k>/`): `--model standup/dgn/seed0`.
    pub models: Option<PathBuf>,
    /// Root of the training configs (`<task>/<method>.toml`): `train --config standup/dgn`.
    pub configs: Option<PathBuf>,
}

impl Shipped {
    /// `name` as given when it exists as a path (or nothing ships), else the shipped file
    /// or folder `root/name` (with `extension` added when `name` has none) if that exists.
    fn resolve(root: Option<&Path>, name: &Path, extension: &str) -> PathBuf {
        if name.exists() {
            return name.to_path_buf();
        }
        let Some(root) = root else {
            return name.to_path_buf();
        };
        let mut shipped = root.join(name);
        if !extension.is_empty() && shipped.extension().is_none() {
            shipped.set_extension(extension);
        }
        if name.is_relative() && shipped.exists() {
            shipped
        } else {
            name.to_path_buf()
        }
    }

    /// A `--model` argument: a path, else a shipped model's run folder.
    pub fn model(&self, name: &str) -> String {
        let p = Self::resolve(self.models.as_deref(), Path::new(name), "");
        p.to_string_lossy().into_owned()
    }

    /// A `--config` argument: a path, else a shipped training config (`.toml` optional).
    pub fn config(&self, name: &Path) -> PathBuf {
        Self::resolve(self.configs.as_deref(), name, "toml")
    }
}

/// Parses `args` (the program's name first, as `std::env::args_os` gives it) and runs the
/// command; returns the process's exit status: 0 done (or help printed), 1 the command
/// failed (its message on stderr), 2 the command line is wrong (clap's message).
pub fn main_with_args<I, T>(args: I, shipped: &Shipped) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let args: Vec<OsString> = args.into_iter().map(Into::into).collect();
    let code = match Cli::try_parse_from(&args) {
        Err(e) => {
            // Help and version go to stdout with status 0, usage errors to stderr.
            let _ = e.print();
            e.exit_code()
        }
        Ok(cli) => {
            let line = args
                .iter()
                .map(|a| a.to_string_lossy())
                .collect::<Vec<_>>()
                .join(" ");
            match run(cli, &line, shipped) {
                Ok(()) => 0,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    1
                }
            }
        }
    };
    let _ = std::io::stdout().flush();
    code
}

/// The checks every command makes on its numbers before it reads a file or starts any work,
/// from the parsed command line alone: the ranges the libraries enforce (clap's own ranges
/// refuse most values first; the fuzzer holds the two to agree).
fn preflight(cli: &Cli) -> Result<()> {
    match &cli.command {
        Command::Record { steps, .. } => {
            anyhow::ensure!(
                (1..=MAX_RECORDED_STEPS).contains(steps),
                "--steps must be in 1..={MAX_RECORDED_STEPS}"
            );
        }
        Command::Eval {
            episodes,
            steps,
            seed,
            ..
        } => limbs_sim::EvalSpec {
            episodes: *episodes,
            steps: *steps,
            seed: *seed,
        }
        .validate()?,
        Command::Suite(args) => limbs_report::suite::SuiteSpec::from(args).validate()?,
        Command::Render(args) => args
            .options([0.0; 3])
            .validate(limbs_sim::record::MAX_FRAMES)?,
        Command::Bench(args) => args.validate()?,
        Command::Scenarios { .. }
        | Command::Train(_)
        | Command::Replay { .. }
        | Command::Plot { .. } => {}
    }
    Ok(())
}

/// Who acts in `record` and `eval`: the model (a path or a shipped name) or the hand-written
/// policy, prepared for the scenario.
fn acting(
    model: Option<String>,
    policy: PolicyName,
    deterministic: bool,
    scenario: &ScenarioArgs,
    shipped: &Shipped,
) -> Result<episodes::Acting> {
    let model = model.map(|m| shipped.model(&m));
    let actor = episodes::Actor {
        model: model.as_deref(),
        policy,
        deterministic,
    };
    actor.prepare(scenario)
}

/// Runs a parsed command line (`line`, as typed, goes into a training run's `command.txt`).
fn run(cli: Cli, line: &str, shipped: &Shipped) -> Result<()> {
    preflight(&cli)?;
    match cli.command {
        Command::Scenarios { show } => episodes::scenarios(show.as_deref()),
        Command::Record {
            scenario,
            model,
            policy,
            deterministic,
            seed,
            steps,
            out,
            html,
        } => {
            let mut acting = acting(model, policy, deterministic, &scenario, shipped)?;
            episodes::record(&mut acting, seed, steps, &out, html.as_deref())
        }
        Command::Train(args) => training::train(&args, line, shipped),
        Command::Eval {
            record: Some(_),
            model: None,
            ..
        } => {
            anyhow::bail!("--record needs --model (use `limbs record --policy ...` for hand-written policies)")
        }
        Command::Eval {
            scenario,
            model,
            policy,
            deterministic,
            episodes,
            steps,
            seed,
            out,
            record,
        } => {
            let mut acting = acting(model, policy, deterministic, &scenario, shipped)?;
            episodes::eval(
                &mut acting,
                &scenario,
                episodes,
                steps,
                seed,
                out.as_deref(),
            )?;
            match record {
                Some(path) => episodes::record(&mut acting, seed, steps, &path, None),
                None => Ok(()),
            }
        }
        Command::Replay { episode, out } => viewing::replay(&episode, &out),
        Command::Plot { models, out } => training::plot(&models, &out),
        Command::Suite(args) => suite::run(&args),
        Command::Render(args) => viewing::render(&args),
        Command::Bench(args) => bench::run(&args),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;
    use limbs_fuzz::{fuzz, Outcome, EXTREMES};
    use proptest::prelude::*;
    use std::any::TypeId;

    /// Every option of every subcommand that takes a number: (subcommand, `--long`,
    /// the other arguments the subcommand requires).
    fn numeric_options() -> Vec<(String, String, Vec<String>)> {
        let numeric = [
            TypeId::of::<usize>(),
            TypeId::of::<u64>(),
            TypeId::of::<u32>(),
            TypeId::of::<u16>(),
            TypeId::of::<i64>(),
            TypeId::of::<f32>(),
            TypeId::of::<f64>(),
        ];
        let mut out = Vec::new();
        for sub in Cli::command().get_subcommands() {
            let required: Vec<String> = sub
                .get_arguments()
                .filter(|a| a.is_required_set())
                .flat_map(|a| match a.get_long() {
                    Some(l) => vec![format!("--{l}"), "out.gif".into()],
                    None => vec!["episode.json".into()],
                })
                .collect();
            for arg in sub.get_arguments() {
                let Some(long) = arg.get_long() else { continue };
                if numeric
                    .iter()
                    .any(|t| arg.get_value_parser().type_id() == *t)
                {
                    out.push((
                        sub.get_name().to_string(),
                        format!("--{long}"),
                        required.clone(),
                    ));
                }
            }
        }
        out
    }

    #[test]
    fn the_exit_status_says_done_failed_or_misused() {
        let none = Shipped::default();
        assert_eq!(main_with_args(["limbs", "--version"], &none), 0);
        assert_eq!(main_with_args(["limbs", "nosuch"], &none), 2);
        assert_eq!(
            main_with_args(["limbs", "eval", "--episodes", "0"], &none),
            2
        );
        assert_eq!(
            main_with_args(["limbs", "scenarios", "--show", "no-such-scenario"], &none),
            1
        );
        assert_eq!(main_with_args(["limbs", "scenarios"], &none), 0);
    }

    #[test]
    fn shipped_names_resolve_where_no_path_exists() {
        let root = std::env::temp_dir().join(format!("limbs-shipped-{}", std::process::id()));
        std::fs::create_dir_all(root.join("models/standup/dgn/seed0")).unwrap();
        std::fs::create_dir_all(root.join("configs/standup")).unwrap();
        std::fs::write(root.join("configs/standup/dgn.toml"), "").unwrap();
        let shipped = Shipped {
            models: Some(root.join("models")),
            configs: Some(root.join("configs")),
        };
        let model = shipped.model("standup/dgn/seed0");
        assert_eq!(Path::new(&model), root.join("models/standup/dgn/seed0"));
        assert_eq!(
            shipped.config(Path::new("standup/dgn")),
            root.join("configs/standup/dgn.toml")
        );
        // A path that exists wins; a name that is neither stays as given (its error names it).
        let here = root.join("configs");
        assert_eq!(shipped.config(&here), here);
        assert_eq!(shipped.model("standup/dgn/seed9"), "standup/dgn/seed9");
        assert_eq!(
            Shipped::default().model("standup/dgn/seed0"),
            "standup/dgn/seed0"
        );
        std::fs::remove_dir_all(&root).ok();
    }

    #[test]
    fn the_numeric_options_are_found() {
        let found: Vec<String> = numeric_options()
            .iter()
            .map(|(s, o, _)| format!("{s} {o}"))
            .collect();
        for want in [
            "eval --episodes",
            "eval --steps",
            "record --steps",
            "suite --jobs",
            "bench --repeats",
            "bench --threads",
            "render --width",
            "train --stop-after-updates",
        ] {
            assert!(found.iter().any(|f| f == want), "{want} not in {found:?}");
        }
    }

    /// Every numeric option with extreme and random values, through clap: nothing panics,
    /// and whatever clap accepts passes the command's own checks ([`preflight`]), so no
    /// number reaches work that would refuse it late (or panic on it).
    #[test]
    fn numeric_options_never_panic_and_clap_agrees_with_the_commands() {
        let options = numeric_options();
        let value = prop_oneof![
            (0..EXTREMES.len()).prop_map(|k| EXTREMES[k].to_string()),
            any::<u64>().prop_map(|v| v.to_string()),
            (0u64..20_000).prop_map(|v| v.to_string()),
            any::<i64>().prop_map(|v| v.to_string()),
            any::<f32>().prop_map(|v| v.to_string()),
            (0u64..5000, 0u64..5000).prop_map(|(a, b)| format!("{a},{b}")),
        ];
        fuzz("CLI numeric options", (any::<u16>(), value), |(pick, v)| {
            let (sub, opt, required) = &options[pick as usize % options.len()];
            let mut argv = vec!["limbs".to_string(), sub.clone()];
            argv.extend(required.iter().cloned());
            argv.push(format!("{opt}={v}"));
            match Cli::try_parse_from(&argv) {
                Ok(cli) => {
                    if let Err(e) = preflight(&cli) {
                        panic!("{argv:?}: clap accepted what the command refuses: {e:#}");
                    }
                    Outcome::Accepted
                }
                Err(e) => {
                    let shown = e.to_string();
                    assert!(
                        shown.contains(opt.as_str()) || shown.contains("--"),
                        "{argv:?}: {shown}"
                    );
                    Outcome::Rejected
                }
            }
        });
    }
}

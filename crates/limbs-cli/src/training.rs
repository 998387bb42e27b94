//! `limbs train` (then the run's curves) and `limbs plot`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use limbs_train::trainer::{self, RunOptions};
use limbs_train::TrainConfig;

use crate::Shipped;

/// Options of `limbs train`.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Training config (TOML), or a shipped config's name where one ships (`standup/dgn`).
    /// Without one: the short stand-up demo `configs/demo.toml`.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Config overrides, `KEY=VALUE` with dotted keys (`ppo.lr=1e-4`, `total_steps=1000000`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Master seed (overrides the config's).
    #[arg(long)]
    seed: Option<u64>,
    /// Run name (overrides the config's; the run folder is <runs-dir>/<name>).
    #[arg(long)]
    name: Option<String>,
    /// Parent folder of runs.
    #[arg(long, default_value = "runs")]
    runs_dir: PathBuf,
    /// Continue a killed run from its folder's latest checkpoint, with the config stored in
    /// it (the folder's config.toml must still say the same).
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Replace the run already in <runs-dir>/<name> (without it, a folder holding a run is
    /// refused).
    #[arg(long, conflicts_with = "resume")]
    overwrite: bool,
    /// Stop once the run has done N updates in all (a resumed run counts those before it),
    /// with a checkpoint there, as if killed: `--resume` continues it on the same schedule
    /// (the learning rate still decays over `total_steps`).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    stop_after_updates: Option<u64>,
    /// Hide the progress bar.
    #[arg(long)]
    quiet: bool,
}

/// The demo config, compiled in so that `limbs train` works from any folder.
const DEMO: &str = include_str!("../../../configs/demo.toml");

/// A training run as asked for, by `limbs train` or by the Python package's `limbs.train`:
/// the same request trains the same bits either way.
#[derive(Debug, Clone, Default)]
pub struct TrainRequest {
    /// Training config: a TOML path, or a shipped config's name (`standup/dgn`); `None`:
    /// the short stand-up demo (`configs/demo.toml`, compiled in).
    pub config: Option<PathBuf>,
    /// `KEY=VALUE` overrides of the config, applied in order.
    pub overrides: Vec<String>,
    /// Master seed instead of the config's.
    pub seed: Option<u64>,
    /// Run name instead of the config's (the run folder is `runs_dir/name`).
    pub name: Option<String>,
    /// Continue the run in this folder from its latest checkpoint (nothing else may be set).
    pub resume: Option<PathBuf>,
}

impl TrainRequest {
    /// The options of `limbs train`.
    fn of_args(args: &TrainArgs) -> Self {
        TrainRequest {
            config: args.config.clone(),
            overrides: args.overrides.clone(),
            seed: args.seed,
            name: args.name.clone(),
            resume: args.resume.clone(),
        }
    }

    /// The resolved config of a fresh run (the config file or the demo, then the overrides,
    /// the seed and the name), validated.
    pub fn resolve(&self, shipped: &Shipped) -> Result<TrainConfig> {
        let mut cfg = match &self.config {
            Some(p) => TrainConfig::from_toml_file(&shipped.config(p))?,
            None => TrainConfig::from_toml_str(DEMO, "configs/demo.toml")?,
        };
        cfg = cfg.with_overrides(&self.overrides)?;
        if let Some(s) = self.seed {
            cfg.seed = s;
        }
        if let Some(n) = &self.name {
            cfg.name = n.clone();
        }
        cfg.validate()?;
        Ok(cfg)
    }

    /// Trains (or resumes) as asked, into `opts.runs_dir`, then draws the run's curves
    /// (`curves.{png,svg}` in the run folder). The no-argument demo replaces its own earlier
    /// run (the README's first command runs again); any other run refuses a folder holding
    /// one unless `opts.overwrite`.
    pub fn run(&self, opts: &RunOptions, shipped: &Shipped) -> Result<trainer::RunSummary> {
        let s = if let Some(dir) = &self.resume {
            if !self.overrides.is_empty()
                || self.seed.is_some()
                || self.name.is_some()
                || self.config.is_some()
            {
                bail!("--resume continues a run with the config stored in its checkpoint; it takes no --config, --set, --seed or --name");
            }
            println!("resuming {}", dir.display());
            trainer::resume(dir, opts)?
        } else {
            let demo = self.config.is_none() && self.name.is_none();
            let cfg = self.resolve(shipped)?;
            let folder = opts.runs_dir.join(&cfg.name);
            let replace_demo = demo && !opts.overwrite && folder.join("config.toml").exists();
            if replace_demo {
                println!("replacing the earlier demo run in {}", folder.display());
            }
            let opts = RunOptions {
                overwrite: opts.overwrite || replace_demo,
                ..opts.clone()
            };
            println!(
                "training {} on {} for {} env steps ({} arenas) -> {}",
                cfg.method,
                cfg.env.scenario,
                cfg.total_steps,
                cfg.env.num_envs,
                folder.display()
            );
            trainer::train(cfg, &opts)?
        };
        let cfg = &s.config;
        limbs_report::run_curves::run_folder_curves(
            &s.dir,
            &format!("{} on {}", cfg.method, cfg.env.scenario),
        )?;
        Ok(s)
    }
}

/// Runs `limbs train` (`line`: the command line, for the run's `command.txt`).
pub fn train(args: &TrainArgs, line: &str, shipped: &Shipped) -> Result<()> {
    let opts = RunOptions {
        runs_dir: args.runs_dir.clone(),
        command_line: line.to_string(),
        overwrite: args.overwrite,
        progress: !args.quiet,
        stop_after_updates: args.stop_after_updates.map(|n| n as usize),
        ..RunOptions::default()
    };
    let s = TrainRequest::of_args(args).run(&opts, shipped)?;
    let eval = match &s.final_eval {
        Some(e) => format!(
            "score {:.2} ± {:.2}, normalised {:.3} ± {:.3}, mean assembly size {:.2}{}",
            e.score_mean,
            e.score_std,
            e.normalized_mean,
            e.normalized_std,
            e.mean_assembly_size,
            if e.unstable_episodes > 0 {
                format!(", {} unstable episodes", e.unstable_episodes)
            } else {
                String::new()
            }
        ),
        None => "none logged".into(),
    };
    if s.already_finished {
        println!(
            "already finished: {} env steps, nothing to train. Last evaluation: {eval}. Run folder: {}",
            s.global_step,
            s.dir.display()
        );
    } else if s.stopped_early {
        println!(
            "stopped at {} env steps with a checkpoint ({:.0} s); `limbs train --resume {}` continues it",
            s.global_step,
            s.elapsed_s,
            s.dir.display()
        );
    } else {
        println!(
            "done: {} env steps in {:.0} s ({:.0} steps/s). Evaluation: {eval}. Run folder: {}",
            s.global_step,
            s.elapsed_s,
            s.global_step as f64 / s.elapsed_s.max(1e-9),
            s.dir.display()
        );
    }
    Ok(())
}

/// `limbs plot`: the training curves of a models tree, with the last evaluation per method.
pub fn plot(models: &str, out: &str) -> Result<()> {
    let drawn = limbs_report::training_curves::training_curves(Path::new(models), Path::new(out))?;
    for (task, curves) in &drawn.tasks {
        for c in curves {
            if let Some(&(step, mean, band)) = c.points.last() {
                println!(
                    "{task} / {} ({} seed(s)): last evaluation at {step} env steps: {mean:.3} ± {band:.3} limb lengths",
                    c.method, c.seeds
                );
            }
        }
    }
    for stem in &drawn.figures {
        println!("wrote {out}/{stem}.png and .svg");
    }
    println!("wrote {out}/training-curves.csv (every method's curve)");
    let (root, dir) = (Path::new(models), Path::new(out));
    let panels = limbs_report::appendix::assembly_sizes_over_training(root, dir)?;
    if !panels.is_empty() {
        println!(
            "wrote {out}/assembly-sizes-training.png, .svg and .csv ({} runs' groups)",
            panels.len()
        );
    }
    let points = limbs_report::appendix::limb_count(root, dir)?;
    for p in &points {
        println!(
            "limb count: {} / monolithic-fixed on {} limbs ({} run(s), {} env steps): {:.3} ± {:.3}",
            p.task, p.limbs, p.runs, p.budget, p.score, p.spread
        );
    }
    if !points.is_empty() {
        println!("wrote {out}/limb-count.png, .svg and .csv");
    }
    Ok(())
}

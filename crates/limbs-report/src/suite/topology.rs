//! Control across topology changes: the reward and the value error in the `window` steps
//! after each link and each unlink event, against the steps after no change, for every model
//! of a self-assembling method on its training scenario's test episodes (the suite's
//! protocol: its episodes, steps, seed, actions and each model's test arena).
//!
//! An event is a step whose actions changed the arena's assembly graph: a *link* step gained
//! at least one parent–child edge, an *unlink* step lost one (a step may be both). The steps
//! after it are the next `window` steps of the same episode. A step after no change lies in no
//! event's window. Per step, the reward is the mean over limbs (what the score sums) and the
//! value error the mean over limbs of `|V − G|`: the value the policy predicted for the step's
//! observation against the discounted return that followed, both in raw reward units (the
//! value head predicts scaled rewards: it is divided by the run's reward scale, `1/σ` of its
//! discounted returns at the end of training), the return bootstrapped with the predicted
//! value of the final observation when the episode is cut at `steps`.

use super::*;
use limbs_sim::{Forest, LimbAction, VecEnv, OBS_DIM};

/// Steps after an event that the table reads (the `k` of the question).
pub const TOPOLOGY_WINDOW: usize = 10;

/// The rows of one model.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TopologyRow {
    /// Task folder.
    pub task: String,
    /// Method name.
    pub method: String,
    /// Seed folder.
    pub seed: String,
    /// Link steps and unlink steps over all episodes.
    pub events: [usize; 2],
    /// Steps after a link, after an unlink, after no change (the samples of each mean).
    pub steps: [usize; 3],
    /// Mean reward per limb-step after a link, after an unlink, after no change.
    pub reward: [f64; 3],
    /// Mean value error (raw reward units) after a link, after an unlink, after no change.
    pub value_error: [f64; 3],
}

/// The three kinds of step the table compares.
const AFTER_LINK: usize = 0;
const AFTER_UNLINK: usize = 1;
const STEADY: usize = 2;

/// Per kind of step, its (reward, value error) samples; and the link and unlink steps.
type Samples = ([Vec<(f64, f64)>; 3], [usize; 2]);

/// Evaluates one model: its test episodes on the training scenario, step by step.
fn topology_of(model: &Path, scenario: &str, args: &SuiteSpec, window: usize) -> Result<Samples> {
    let (loaded, cfg) = pair_setup(model, scenario, None, args)?;
    let gamma = loaded.meta.config.ppo.gamma;
    let scaled = loaded.meta.config.ppo.scale_rewards;
    let value_scale = if scaled {
        (loaded.meta.reward_scaler.rms.var[0] + 1e-8).sqrt()
    } else {
        1.0
    };
    let mode = if args.sampled {
        ActionMode::Sampled
    } else {
        ActionMode::Deterministic
    };
    let mut agent = loaded.into_agent(mode);
    let spec = EvalSpec {
        episodes: args.episodes,
        steps: args.steps,
        seed: args.seed,
    };
    let mut envs: VecEnv = limbs_sim::evaluation::start_episodes(&cfg, spec)?;
    agent.reset(spec.seed);
    let (e, n) = (envs.num_envs(), envs.num_limbs());
    let mut actions = vec![LimbAction::default(); e * n];
    // Per env and step: reward and value per limb, and the step's events.
    let mut rewards = vec![Vec::with_capacity(spec.steps * n); e];
    let mut values = vec![Vec::with_capacity(spec.steps * n); e];
    let mut events: Vec<Vec<(bool, bool)>> = vec![Vec::with_capacity(spec.steps); e];
    let mut last_values = vec![vec![0.0f32; n]; e];
    let mut done = vec![false; e];
    // Whether each episode ended by termination (no bootstrap) rather than at the cut.
    let mut terminated = vec![false; e];
    for _ in 0..spec.steps {
        let before: Vec<Vec<i32>> = envs.envs().iter().map(parents_of).collect();
        agent.act_rows(envs.observations(), envs.forest(), &mut actions);
        let step_values: Vec<f32> = agent.samples().iter().map(|s| s.value).collect();
        envs.step(&actions)?;
        for k in 0..e {
            if done[k] {
                continue;
            }
            let o = envs.outcomes()[k];
            let ended = o.terminated || o.truncated;
            let after = if ended {
                parents_in(&envs.final_graphs()[k])
            } else {
                parents_of(&envs.envs()[k])
            };
            let linked = after
                .iter()
                .zip(&before[k])
                .any(|(&a, &b)| a >= 0 && a != b);
            let unlinked = after
                .iter()
                .zip(&before[k])
                .any(|(&a, &b)| b >= 0 && a != b);
            events[k].push((linked, unlinked));
            rewards[k].extend_from_slice(&envs.rewards()[k * n..(k + 1) * n]);
            values[k].extend_from_slice(&step_values[k * n..(k + 1) * n]);
            if ended {
                done[k] = true;
                terminated[k] = o.terminated;
                let obs = &envs.final_observations()[k * n * OBS_DIM..(k + 1) * n * OBS_DIM];
                let mut f = Forest::new();
                f.push_graph(&envs.final_graphs()[k]);
                last_values[k] = agent.values(obs, &f);
            }
        }
        if done.iter().all(|&d| d) {
            break;
        }
    }
    let mut out: [Vec<(f64, f64)>; 3] = Default::default();
    let mut counts = [0usize; 2];
    for k in 0..e {
        let steps = events[k].len();
        // Discounted returns per limb, bootstrapped at the cut (none after a termination).
        let mut ret: Vec<f64> = (0..n)
            .map(|i| {
                if terminated[k] {
                    0.0
                } else {
                    last_values[k][i] as f64 * value_scale
                }
            })
            .collect();
        let mut step_reward = vec![0.0f64; steps];
        let mut step_error = vec![0.0f64; steps];
        for t in (0..steps).rev() {
            let mut err = 0.0;
            let mut rew = 0.0;
            for i in 0..n {
                let r = rewards[k][t * n + i] as f64;
                ret[i] = r + gamma * ret[i];
                rew += r;
                err += (values[k][t * n + i] as f64 * value_scale - ret[i]).abs();
            }
            step_reward[t] = rew / n as f64;
            step_error[t] = err / n as f64;
        }
        // Which window each step lies in.
        let mut after = vec![[false; 2]; steps];
        for (t, &(linked, unlinked)) in events[k].iter().enumerate() {
            counts[0] += linked as usize;
            counts[1] += unlinked as usize;
            let end = (t + 1 + window).min(steps);
            for a in after[(t + 1).min(end)..end].iter_mut() {
                a[AFTER_LINK] |= linked;
                a[AFTER_UNLINK] |= unlinked;
            }
        }
        for t in 0..steps {
            let sample = (step_reward[t], step_error[t]);
            if after[t][AFTER_LINK] {
                out[AFTER_LINK].push(sample);
            }
            if after[t][AFTER_UNLINK] {
                out[AFTER_UNLINK].push(sample);
            }
            if !after[t][AFTER_LINK] && !after[t][AFTER_UNLINK] {
                out[STEADY].push(sample);
            }
        }
    }
    Ok((out, counts))
}

fn parents_in(g: &limbs_sim::AssemblyGraph) -> Vec<i32> {
    (0..g.len())
        .map(|i| g.parent(i).map_or(-1, |p| p as i32))
        .collect()
}

fn parents_of(env: &limbs_sim::Env) -> Vec<i32> {
    parents_in(env.graph())
}

/// Every self-assembling model of the tree on its training scenario, `window` steps after
/// each event: one row per model, sorted by task, method and seed.
pub fn topology_changes(args: &SuiteSpec, window: usize) -> Result<Vec<TopologyRow>> {
    let root = Path::new(&args.models);
    let mut models = Vec::new();
    for sec in TABLE1 {
        for (method, seed, dir) in models_of(root, sec, args.weights).0 {
            let dynamic = method
                .parse::<Method>()
                .is_ok_and(|m| m.body() == limbs_policy::Body::Dynamic);
            if dynamic {
                models.push((sec.task, sec.training.1, method, seed, dir));
            }
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.max(1))
        .build()
        .map_err(|e| ReportError::Models {
            root: args.models.clone(),
            message: format!("cannot start {} evaluation threads: {e}", args.jobs),
        })?;
    let rows: Vec<Result<TopologyRow>> = pool.install(|| {
        models
            .par_iter()
            .map(|(task, scenario, method, seed, dir)| {
                let (samples, events) = topology_of(dir, scenario, args, window)?;
                let mean = |v: &[(f64, f64)], f: fn(&(f64, f64)) -> f64| {
                    if v.is_empty() {
                        f64::NAN
                    } else {
                        v.iter().map(f).sum::<f64>() / v.len() as f64
                    }
                };
                Ok(TopologyRow {
                    task: task.to_string(),
                    method: method.clone(),
                    seed: seed.clone(),
                    events,
                    steps: [0, 1, 2].map(|k| samples[k].len()),
                    reward: [0, 1, 2].map(|k| mean(&samples[k], |s| s.0)),
                    value_error: [0, 1, 2].map(|k| mean(&samples[k], |s| s.1)),
                })
            })
            .collect()
    });
    rows.into_iter().collect()
}

/// Writes `topology-changes.csv` (one row per model) and `topology-changes.md` (per task and
/// method, the means over seeds) into `args.out`.
pub fn write_topology(rows: &[TopologyRow], args: &SuiteSpec, window: usize) -> Result<()> {
    let out = Path::new(&args.out);
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let mut csv = String::from(
        "task,method,seed,link_steps,unlink_steps,steps_after_link,steps_after_unlink,steady_steps,\
         reward_after_link,reward_after_unlink,reward_steady,value_error_after_link,value_error_after_unlink,value_error_steady\n",
    );
    for r in rows {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.task,
            r.method,
            r.seed,
            r.events[0],
            r.events[1],
            r.steps[0],
            r.steps[1],
            r.steps[2],
            r.reward[0],
            r.reward[1],
            r.reward[2],
            r.value_error[0],
            r.value_error[1],
            r.value_error[2]
        ));
    }
    let path = out.join("topology-changes.csv");
    std::fs::write(&path, csv).map_err(|e| io_err(&path, e))?;
    let mut md = format!(
        "# Control across topology changes\n\nGenerated by `limbs suite --topology --models {} --out {}` ({} episodes x {} steps per model on its training scenario, {} actions, evaluation seed {}).\n\
         For every model of a self-assembling method: the mean reward per limb-step and the mean value error (|V − G| per limb, raw reward units, G the discounted return that followed, bootstrapped at the cut) in the {window} steps after each step that linked (a limb docked) or unlinked, against the steps after no change. Means over seeds (each seed: over its steps); in brackets the ratio to the steps after no change. Events: link and unlink steps summed over seeds. Per seed: `topology-changes.csv`.\n",
        args.models,
        args.out,
        args.episodes,
        args.steps,
        if args.sampled { "sampled" } else { "deterministic (mean)" },
        args.seed
    );
    let mut groups: BTreeMap<(String, usize, String), Vec<&TopologyRow>> = BTreeMap::new();
    for r in rows {
        let order = r
            .method
            .parse::<Method>()
            .map_or(usize::MAX, |m| m as usize);
        groups
            .entry((r.task.clone(), order, r.method.clone()))
            .or_default()
            .push(r);
    }
    let mut task = String::new();
    for ((t, _, method), rs) in &groups {
        if *t != task {
            task = t.clone();
            md.push_str(&format!(
                "\n## {t}\n\n| method | seeds | link / unlink steps | reward after link | after unlink | after no change | value error after link | after unlink | after no change |\n|---|---|---|---|---|---|---|---|---|\n"
            ));
        }
        let mean = |f: &dyn Fn(&TopologyRow) -> f64| -> f64 {
            let v: Vec<f64> = rs.iter().map(|r| f(r)).filter(|x| x.is_finite()).collect();
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let cell = |k: usize, f: &dyn Fn(&TopologyRow, usize) -> f64| -> String {
            let m = mean(&|r| f(r, k));
            if k == STEADY {
                format!("{m:.4}")
            } else {
                let base = mean(&|r| f(r, STEADY));
                format!("{m:.4} ({:.2})", m / base)
            }
        };
        let reward = |r: &TopologyRow, k: usize| r.reward[k];
        let error = |r: &TopologyRow, k: usize| r.value_error[k];
        let links: usize = rs.iter().map(|r| r.events[0]).sum();
        let unlinks: usize = rs.iter().map(|r| r.events[1]).sum();
        md.push_str(&format!(
            "| {method} | {} | {links} / {unlinks} | {} | {} | {} | {} | {} | {} |\n",
            rs.len(),
            cell(AFTER_LINK, &reward),
            cell(AFTER_UNLINK, &reward),
            cell(STEADY, &reward),
            cell(AFTER_LINK, &error),
            cell(AFTER_UNLINK, &error),
            cell(STEADY, &error),
        ));
    }
    let path = out.join("topology-changes.md");
    std::fs::write(&path, md).map_err(|e| io_err(&path, e))?;
    // The figure: per task, the ratios to the steps after no change, after a link (x = 0)
    // and after an unlink (x = 1), one line per method.
    let mut panels = Vec::new();
    let tasks: Vec<String> = {
        let mut t: Vec<String> = groups.keys().map(|k| k.0.clone()).collect();
        t.dedup();
        t
    };
    for task in &tasks {
        for (what, pick) in [
            (
                "reward",
                (|r: &TopologyRow, k: usize| r.reward[k]) as fn(&TopologyRow, usize) -> f64,
            ),
            ("value error", |r: &TopologyRow, k: usize| r.value_error[k]),
        ] {
            let series = groups
                .iter()
                .filter(|(k, _)| &k.0 == task)
                .map(|((_, _, method), rs)| {
                    let mean =
                        |k: usize| rs.iter().map(|r| pick(r, k)).sum::<f64>() / rs.len() as f64;
                    let base = mean(STEADY);
                    crate::figures::Series {
                        label: method.clone(),
                        color: crate::figures::method_color(method),
                        dashed: false,
                        points: [AFTER_LINK, AFTER_UNLINK]
                            .into_iter()
                            .filter(|&k| rs.iter().any(|r| r.reward[k].is_finite()))
                            .map(|k| (k as f64, mean(k) / base, 0.0))
                            .collect(),
                    }
                })
                .collect();
            panels.push(crate::figures::LinePanel {
                title: format!("{task}: {what}"),
                x_desc: "0: after a link, 1: after an unlink".into(),
                y_desc: format!("{what} / after no change"),
                series,
            });
        }
    }
    if !panels.is_empty() {
        crate::figures::write_line_panels(&out.join("topology-changes"), &panels, (420, 360))?;
    }
    Ok(())
}

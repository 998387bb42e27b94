//! The paper's test protocol, checked on the shipped models: every test episode that
//! `limbs suite` runs (every pair of its plan: each shipped method and task, Tables 1 and 2
//! and the limb sweep) starts as the paper's do — every limb low on the ground, the links as
//! the method's body says (none for a dynamic body, one chain for a fixed one) and no
//! scripted step taken — whatever start curriculum the model trained with. `limbs eval` and
//! `limbs record` build their arena with the same `Loaded::test_scenario`.

use std::collections::BTreeSet;

use limbs_policy::Body;
use limbs_report::suite::{SuitePlan, SuiteSpec};

/// The highest a limb's top may stand above the ground it lies on in a first frame (m): a
/// lying limb of the shipped sizes (radius 0.1 m) stands 0.22 m with its spawn clearance.
const LOW: f32 = 0.3;

#[test]
fn every_test_episode_of_the_suite_starts_apart_or_as_a_chain_lying_on_the_ground() {
    let out = std::env::temp_dir().join(format!("limbs-protocol-{}", std::process::id()));
    let spec = SuiteSpec {
        models: concat!(env!("CARGO_MANIFEST_DIR"), "/../../models").into(),
        out: out.display().to_string(),
        // The suite's seed and episode count: the very episodes the tables report.
        ..SuiteSpec::default()
    };
    let plan = SuitePlan::new(&spec).expect("the shipped models plan");
    assert!(plan.skipped.is_empty(), "skipped: {:?}", plan.skipped);
    let (mut pairs, mut episodes) = (0, 0);
    let mut seen: BTreeSet<(String, &'static str)> = BTreeSet::new();
    let mut highest = 0.0f32;
    plan.visit_starts(&spec, |p| {
        pairs += 1;
        let task = p.key.split('/').next().unwrap().to_string();
        seen.insert((task, p.method.name()));
        for (k, env) in p.episodes.envs().iter().enumerate() {
            episodes += 1;
            let cfg = env.config();
            let (half, radius) = (cfg.limb.half_segment(), cfg.limb.radius);
            // The ground each limb lies on: the highest tile under its footprint (the segment
            // between its tips, widened by its radius); a fixed chain is one straight body
            // laid over the highest ground under any of its limbs.
            let footprint = |s: &limbs_sim::LimbState| {
                let (a, b) = (s.child_end, s.parent_end);
                let mut ground = f32::MIN;
                for t in 0..=10 {
                    let t = t as f32 / 10.0;
                    let (x, y) = (a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]));
                    for (dx, dy) in [(0.0, 0.0), (radius, 0.0), (-radius, 0.0), (0.0, radius), (0.0, -radius)] {
                        ground = ground.max(env.terrain().height_at(x + dx, y + dy));
                    }
                }
                ground
            };
            let states = env.limb_states();
            let body_ground = states.iter().map(footprint).fold(f32::MIN, f32::max);
            for (i, s) in states.iter().enumerate() {
                let ground = match p.method.body() {
                    Body::Dynamic => footprint(s),
                    Body::FixedChain => body_ground,
                };
                let above = s.top(half, radius) - ground;
                highest = highest.max(above);
                assert!(
                    above <= LOW,
                    "{} episode {k}: limb {i}'s top stands {above:.3} m above the ground at frame 0",
                    p.key
                );
                assert!(
                    s.axis()[2].abs() <= 0.05,
                    "{} episode {k}: limb {i} does not lie flat at frame 0 (axis z {:.3})",
                    p.key,
                    s.axis()[2]
                );
            }
            let parents = env.graph().parents();
            match p.method.body() {
                Body::Dynamic => assert!(
                    parents.iter().all(|&q| q < 0),
                    "{} episode {k}: a dynamic body starts linked: {parents:?}",
                    p.key
                ),
                Body::FixedChain => assert!(
                    parents.iter().filter(|&&q| q < 0).count() == 1
                        && env.episode_stats().max_assembly_size == parents.len(),
                    "{} episode {k}: a fixed body starts as one chain: {parents:?}",
                    p.key
                ),
            }
            assert_eq!(
                env.episode_stats().length,
                0,
                "{} episode {k}: steps were taken before the episode",
                p.key
            );
        }
    })
    .unwrap();
    std::fs::remove_dir_all(&out).ok();
    // Every shipped method on every task was visited.
    for task in ["standup", "standup-wind", "locomotion"] {
        for method in [
            "dgn",
            "dgn-nomsg",
            "dgn-static",
            "monolithic-dynamic",
            "monolithic-fixed",
        ] {
            assert!(
                seen.contains(&(task.to_string(), method)),
                "{task}/{method} not in the plan"
            );
        }
    }
    println!(
        "{pairs} pairs, {episodes} test episodes: every limb within {highest:.3} m of the ground at frame 0"
    );
}

//! The topology-change table on the shipped models: one row per self-assembling model, and
//! every test step counted once as after a link, after an unlink (or both), or after no
//! change.

use limbs_policy::{Body, Method};
use limbs_report::suite::{topology_changes, write_topology, SuiteSpec, TOPOLOGY_WINDOW};

#[test]
fn every_step_of_every_self_assembling_model_falls_in_a_window_or_after_no_change() {
    let out = std::env::temp_dir().join(format!("limbs-topology-{}", std::process::id()));
    let spec = SuiteSpec {
        models: concat!(env!("CARGO_MANIFEST_DIR"), "/../../models").into(),
        out: out.display().to_string(),
        episodes: 3,
        steps: 120,
        ..SuiteSpec::default()
    };
    let rows = topology_changes(&spec, TOPOLOGY_WINDOW).unwrap();
    assert!(!rows.is_empty());
    let mut linked = 0;
    for r in &rows {
        let m: Method = r.method.parse().unwrap();
        assert_eq!(
            m.body(),
            Body::Dynamic,
            "{}: a fixed body never changes",
            r.method
        );
        let total = spec.episodes * spec.steps;
        let after_some = total - r.steps[2];
        // The steps after an event are the union of the two windows.
        assert!(r.steps[0].max(r.steps[1]) <= after_some, "{r:?}");
        assert!(after_some <= r.steps[0] + r.steps[1], "{r:?}");
        // Each event opens a window of up to TOPOLOGY_WINDOW steps.
        assert!(r.steps[0] <= r.events[0] * TOPOLOGY_WINDOW, "{r:?}");
        assert!(r.steps[1] <= r.events[1] * TOPOLOGY_WINDOW, "{r:?}");
        assert!(r
            .reward
            .iter()
            .chain(&r.value_error)
            .all(|v| !v.is_infinite()));
        linked += r.events[0];
    }
    assert!(linked > 0, "the shipped self-assembling models link");
    write_topology(&rows, &spec, TOPOLOGY_WINDOW).unwrap();
    let md = std::fs::read_to_string(out.join("topology-changes.md")).unwrap();
    assert!(md.contains("| dgn |"), "{md}");
    let csv = std::fs::read_to_string(out.join("topology-changes.csv")).unwrap();
    assert_eq!(csv.lines().count(), rows.len() + 1);
    std::fs::remove_dir_all(&out).ok();
}

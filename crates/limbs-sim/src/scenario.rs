//! Named, data-driven scenarios: the TOML files under `scenarios/` at the repository root,
//! compiled into the library (found by the build script: a new scenario is a new file), one
//! per row of the paper's Tables 1 and 2.
//!
//! [`load`] takes a shipped name (`standup-more`) or a path to a user's own TOML file
//! (anything ending in `.toml`); both go through the same parser and validation.

use crate::config::EnvConfig;
use crate::error::{SimError, SimResult};

include!(concat!(env!("OUT_DIR"), "/scenarios.rs"));

/// Names of the shipped scenarios, sorted (their files' stems).
pub fn names() -> Vec<&'static str> {
    SHIPPED.iter().map(|(n, _)| *n).collect()
}

/// Loads a shipped scenario by name, or a TOML file by path (a name ending in `.toml`).
pub fn load(name: &str) -> SimResult<EnvConfig> {
    if name.ends_with(".toml") {
        let text = crate::files::read_text_limited(
            std::path::Path::new(name),
            crate::files::MAX_CONFIG_BYTES,
            "scenario files",
        )
        .map_err(|e| SimError::Io {
            path: name.to_string(),
            message: e.to_string(),
        })?;
        return EnvConfig::from_toml_str(&text, name);
    }
    match SHIPPED.iter().find(|(n, _)| *n == name) {
        Some((n, text)) => EnvConfig::from_toml_str(text, n),
        None => Err(SimError::UnknownScenario {
            name: name.to_string(),
            available: names().join(", "),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Task;

    #[test]
    fn every_shipped_scenario_parses_and_is_named_after_its_file() {
        assert_eq!(SHIPPED.len(), 19);
        for (name, _) in SHIPPED {
            let cfg = load(name).unwrap();
            assert_eq!(&cfg.name, name);
            let expected = if name.starts_with("standup") {
                Task::Standup
            } else {
                Task::Locomotion
            };
            assert_eq!(cfg.task, expected, "{name}");
        }
    }

    #[test]
    fn unknown_scenario_lists_the_shipped_ones() {
        let e = load("standup-upside-down").unwrap_err().to_string();
        assert!(
            e.contains("standup-upside-down") && e.contains("locomotion-gaps"),
            "{e}"
        );
    }

    #[test]
    fn limb_counts_follow_the_tables() {
        assert_eq!(load("standup-more").unwrap().episode.num_limbs, 12);
        assert_eq!(load("standup-fewer").unwrap().episode.num_limbs, 4);
        let w = load("standup-wind-water-more-strong").unwrap();
        assert!(
            w.water.enabled
                && w.wind.enabled
                && w.wind.rate > load("standup-wind").unwrap().wind.rate
        );
    }
}

//! The plan of a comparison: the request of `dnmpc compare` validated into
//! settings, configurations and scenarios before anything is flown.

use std::path::PathBuf;

use serde::Serialize;

use super::profile::{profile, Profile};
use super::{BASELINE, DEFAULT_CONFIGS, SCENARIOS};
use crate::controllers;
use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::settings::{leaf_keys, ConfigSource, Settings};

/// What a comparison is asked to fly, as the command line gives it; [`plan`]
/// validates it.
#[derive(Debug, Clone, PartialEq)]
pub struct Request {
    /// Profile name (see [`super::PROFILES`]).
    pub profile: String,
    /// Configurations to compare; empty means [`DEFAULT_CONFIGS`].
    pub configs: Vec<String>,
    /// Whether to fly the cascaded-PID baseline as a reference column.
    pub baseline: bool,
    /// Factor on the three scenario durations, in (0, 1].
    pub duration_scale: f64,
    /// Runs in parallel (threads), 1 to 16.
    pub jobs: usize,
    /// Configuration file and `--set` overrides.
    pub source: ConfigSource,
}

/// A profile override that was not applied, and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Skipped {
    /// The `key=value`.
    pub set: String,
    /// Why it was skipped.
    pub reason: String,
}

/// Everything decided before flying: validated settings, configurations,
/// scenarios.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The profile.
    pub profile: &'static Profile,
    /// The profile's overrides that were applied (`key=value`).
    pub profile_sets: Vec<String>,
    /// The profile's optional overrides the settings do not offer.
    pub profile_skipped: Vec<Skipped>,
    /// The user's `--set`s, applied after the profile.
    pub user_sets: Vec<String>,
    /// The `--config` file.
    pub config_file: Option<PathBuf>,
    /// The settings every run uses (durations already scaled).
    pub settings: Settings,
    /// The compared configurations, then the baseline if any.
    pub configs: Vec<String>,
    /// The baseline among `configs`, if flown.
    pub baseline: Option<String>,
    /// Scenario names.
    pub scenarios: Vec<String>,
    /// Factor applied to the scenario durations.
    pub duration_scale: f64,
    /// Threads.
    pub jobs: usize,
}

/// Validates a [`Request`] into a [`Plan`]: profile, settings, durations,
/// controllers (each built once), scenarios. Nothing is written.
pub fn plan(request: &Request) -> Result<Plan> {
    let profile = profile(&request.profile)?;
    let keys = leaf_keys();
    let mut profile_sets = Vec::new();
    let mut profile_skipped = Vec::new();
    for o in profile.overrides {
        let set = format!("{}={}", o.key, o.value);
        if keys.iter().any(|k| k == o.key) {
            profile_sets.push(set);
        } else if o.optional {
            profile_skipped.push(Skipped {
                set,
                reason: "these settings have no such key (the option is not offered by this build)"
                    .into(),
            });
        } else {
            return Err(Error::invalid(
                "--profile",
                format!(
                    "profile '{}' sets '{}', which these settings do not have; see `dnmpc config --print`",
                    profile.name, o.key
                ),
            ));
        }
    }
    let mut sets = profile_sets.clone();
    sets.extend(request.source.set.iter().cloned());
    let mut settings = Settings::load(request.source.config.as_deref(), &sets)?;
    let scale = request.duration_scale;
    if !(scale.is_finite() && scale > 0.0 && scale <= 1.0) {
        return Err(Error::invalid(
            "--duration-scale",
            format!("got {scale}; allowed: a number in (0, 1]"),
        ));
    }
    if scale != 1.0 {
        let sc = &mut settings.scenario;
        sc.step.duration *= scale;
        sc.infinity.duration *= scale;
        sc.rectangles.duration *= scale;
        settings.validate()?;
    }
    if !(1..=16).contains(&request.jobs) {
        return Err(Error::invalid(
            "--jobs",
            format!("got {}; allowed: 1 to 16", request.jobs),
        ));
    }
    let mut configs: Vec<String> = if request.configs.is_empty() {
        DEFAULT_CONFIGS.iter().map(|s| s.to_string()).collect()
    } else {
        request
            .configs
            .iter()
            .map(|s| s.trim().to_string())
            .collect()
    };
    let mut seen = Vec::new();
    for c in &configs {
        if c.is_empty() || seen.contains(c) {
            return Err(Error::invalid(
                "--configs",
                format!(
                    "'{}' is empty or repeated; allowed: distinct names of {}",
                    c,
                    controllers::CONTROLLER_NAMES.join(", ")
                ),
            ));
        }
        seen.push(c.clone());
    }
    let baseline = (request.baseline && !configs.iter().any(|c| c == BASELINE)).then(|| {
        configs.push(BASELINE.to_string());
        BASELINE.to_string()
    });
    for c in &configs {
        controllers::build(c, &settings)?;
    }
    let scenarios: Vec<String> = SCENARIOS.iter().map(|s| s.to_string()).collect();
    for s in &scenarios {
        Scenario::from_name(s, &settings)?;
    }
    Ok(Plan {
        profile,
        profile_sets,
        profile_skipped,
        user_sets: request.source.set.clone(),
        config_file: request.source.config.clone(),
        settings,
        configs,
        baseline,
        scenarios,
        duration_scale: scale,
        jobs: request.jobs,
    })
}

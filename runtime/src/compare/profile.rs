//! Profiles: named lists of `key=value` overrides that `dnmpc compare
//! --profile` applies before the user's `--set`.

use crate::error::{Error, Result};

/// One override of a profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProfileOverride {
    /// Dotted settings key.
    pub key: &'static str,
    /// Value, as `--set` takes it.
    pub value: &'static str,
    /// Applied only if the settings have this key (an option a controller
    /// may not offer); a missing required key is an error.
    pub optional: bool,
    /// What the override reads literally.
    pub why: &'static str,
}

/// A named list of overrides.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Profile {
    /// Name, as `--profile` takes it.
    pub name: &'static str,
    /// One line on what it is.
    pub description: &'static str,
    /// The overrides, applied in order before the user's `--set`.
    pub overrides: &'static [ProfileOverride],
}

/// The profiles of `dnmpc compare --profile`.
pub const PROFILES: &[Profile] = &[
    Profile {
        name: "default",
        description: "SPEC.md's defaults: rotor-feasible input box, w_max at thrust-to-weight 2, soft tilt bound, tuned attitude PID, standard gyroscopic sign",
        overrides: &[],
    },
    Profile {
        name: "literal",
        description: "the paper's literal reading: literal input box, printed gyroscopic sign, printed attitude-PID gains, hard tilt bound",
        overrides: &[
            ProfileOverride {
                key: "constraints.input_set",
                value: "literal",
                optional: false,
                why: "the obvious reading of the unprinted input set: 0 <= T <= 4 b w_max^2, |M| <= l b w_max^2 (not realisable by the rotors)",
            },
            ProfileOverride {
                key: "plant.gyroscopic_sign",
                value: "printed",
                optional: false,
                why: "equation (4) as printed: a minus in both gyroscopic rows",
            },
            ProfileOverride {
                key: "mpc_pid.pid_gains",
                value: "printed",
                optional: true,
                why: "MPC-PID's attitude PID with the printed gains KP = 25, KI = 0.1, KD = 15",
            },
            ProfileOverride {
                key: "constraints.tilt_bound",
                value: "hard",
                optional: true,
                why: "the 15 degree tilt bound as a hard state bound where the angle is a state",
            },
        ],
    },
];

/// The profile called `name`.
pub fn profile(name: &str) -> Result<&'static Profile> {
    PROFILES.iter().find(|p| p.name == name).ok_or_else(|| {
        Error::invalid(
            "--profile",
            format!(
                "unknown profile '{name}'; allowed: {}",
                PROFILES
                    .iter()
                    .map(|p| p.name)
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )
    })
}

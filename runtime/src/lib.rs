//! dnmpc runtime: the quadrotor plant, the controllers' common interface,
//! scenarios, metrics, the cascaded-PID baseline, settings and the `dnmpc`
//! command line.
//!
//! # Conventions (used everywhere in this crate)
//! - Earth frame with z **up**; SI units (m, s, rad, N, N m, rad/s).
//! - Full state, 12 components, in the order
//!   `x y z U V W phi theta psi P Q R` (see [`state`]): position, inertial
//!   velocity, Euler angles, body rates.
//! - Controller output ("wrench"), 4 components, in the order
//!   `T Mphi Mtheta Mpsi` (see [`state::wrench`]): total thrust and the
//!   three moments of equation (5).
//! - Plant inputs: the four rotor speeds `w1..w4` in rad/s, `w_i >= 0`.
//!
//! Equation numbers refer to the paper (Mubdir & Prempain, "Distributed
//! Nonlinear Model Predictive Control for a Quadrotor UAV"); values follow
//! `SPEC.md`.
#![warn(missing_docs)]

pub mod cli;
pub mod codegen;
pub mod compare;
pub mod controller;
pub mod controllers;
pub mod disturbance;
pub mod error;
pub mod metrics;
pub mod montecarlo;
pub mod ocp;
pub mod output;
pub mod pid;
pub mod plant;
pub mod report;
pub mod scenario;
pub mod settings;
pub mod sim;
pub mod state;

pub use controller::{ControlOutput, Controller, SolveInfo, SolveStatus};
pub use error::Error;
pub use scenario::{RefSample, Reference, Scenario};
pub use settings::Settings;
pub use sim::{simulate, Run};

/// The dnmpc version (the crate version), recorded in every `summary.json`.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

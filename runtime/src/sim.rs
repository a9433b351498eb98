//! The simulation loop: a controller flies the plant through a scenario.

use serde::Serialize;

use crate::controller::{Controller, SolveStatus};
use crate::disturbance::{SensorNoise, Wind};
use crate::metrics::{
    obstacle_metrics, rmse, stepinfo, time_stats, Health, ObstacleMetrics, Rmse, StepInfo,
    TimeStats,
};
use crate::plant::Plant;
use crate::scenario::{RefSample, Reference, Scenario};
use crate::settings::Settings;
use crate::state::{wrench::Wrench, State, PHI, PSI, THETA, X, Y, Z};

/// One control step of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// Time of the step (s).
    pub t: f64,
    /// True state at `t` (state order of [`crate::state`]); the controller
    /// saw it with the sensor noise of `[disturbances]`, if any.
    pub state: State,
    /// Reference at `t`.
    pub reference: RefSample,
    /// Controller output `[T, Mphi, Mtheta, Mpsi]` (applied one period late
    /// under `disturbances.computation_delay`).
    pub wrench: Wrench,
    /// Rotor speeds commanded over `[t, t + period)` after saturation
    /// (rad/s); the rotors follow them through the motor lag, if any.
    pub rotor_speeds: [f64; 4],
    /// Solve time of this step (s); 0 when no optimisation ran.
    pub solve_time: f64,
    /// Critical-path solve time (s).
    pub critical_path: f64,
    /// Solver iterations.
    pub iterations: u32,
    /// Solver status, `None` when no optimisation ran.
    pub status: Option<SolveStatus>,
}

/// Metrics of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    /// Tracking RMSE over the control samples (m).
    pub rmse: Rmse,
    /// Solve-time statistics over the steps that ran an optimisation.
    pub solve_time: TimeStats,
    /// Critical-path solve-time statistics.
    pub critical_path: TimeStats,
    /// Health counters.
    pub health: Health,
    /// `stepinfo` of x(t) (step scenario only): yinit = initial x, yfinal =
    /// last sample.
    pub stepinfo: Option<StepInfo>,
    /// Number of control samples.
    pub samples: usize,
    /// Simulated time (s); shorter than the scenario if the run diverged.
    pub simulated_time: f64,
}

/// A finished run: trace and metrics.
#[derive(Debug, Clone)]
pub struct Run {
    /// Controller name.
    pub controller: String,
    /// Scenario name.
    pub scenario: String,
    /// Control period (s).
    pub period: f64,
    /// One row per control step.
    pub trace: Vec<TraceRow>,
    /// The metrics.
    pub metrics: Metrics,
    /// Clearance to the scenario's keep-out cylinders (obstacles scenario only).
    pub obstacles: Option<ObstacleMetrics>,
}

/// Flies `controller` through `scenario` on the plant of `settings`: every
/// `controller.period()` the controller sees the measured state (the true
/// one plus sensor noise), its wrench is allocated to rotor speeds
/// (clipped; one period late under a computation delay), and the plant is
/// integrated with RK4 at `plant.dt` with those speeds commanded and the
/// wind held over each step. Stops early if the run diverges.
pub fn simulate(settings: &Settings, controller: &mut dyn Controller, scenario: &Scenario) -> Run {
    let mut plant = Plant::new(settings);
    let mut wind = Wind::new(settings);
    let mut noise = SensorNoise::new(settings);
    let delay = settings.disturbances.computation_delay;
    let mut pending: Wrench = [plant.derived.hover_thrust, 0.0, 0.0, 0.0];
    let period = controller.period();
    let steps = (scenario.duration / period - 1e-9).ceil().max(0.0) as usize;
    let mut state = scenario.initial_state;
    controller.reset(0.0, &state);
    let mut trace = Vec::with_capacity(steps);
    let mut health = Health::default();
    let limit = settings.sim.divergence_distance;
    for k in 0..steps {
        let t = k as f64 * period;
        let reference = scenario.sample(t);
        let err = (0..3)
            .map(|i| (state[i] - reference.position[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        if state.iter().any(|v| !v.is_finite())
            || err > limit
            || state[PHI].abs() > std::f64::consts::FRAC_PI_2
            || state[THETA].abs() > std::f64::consts::FRAC_PI_2
        {
            health.diverged = true;
            break;
        }
        health.max_tilt = health
            .max_tilt
            .max(state[PHI].abs())
            .max(state[THETA].abs());
        health.max_abs_psi = health.max_abs_psi.max(state[PSI].abs());
        let measured = noise.measure(&state);
        let out = controller.step(t, &measured, scenario);
        let applied = if delay {
            std::mem::replace(&mut pending, out.wrench)
        } else {
            out.wrench
        };
        let w = plant.rotor_speeds(applied);
        let solve = out.solve;
        if let Some(s) = solve {
            if !matches!(s.status, SolveStatus::Solved | SolveStatus::ClosedForm) {
                health.failed_solves += 1;
            }
        }
        trace.push(TraceRow {
            t,
            state,
            reference,
            wrench: out.wrench,
            rotor_speeds: w,
            solve_time: solve.map(|s| s.time.as_secs_f64()).unwrap_or(0.0),
            critical_path: solve.map(|s| s.critical_path.as_secs_f64()).unwrap_or(0.0),
            iterations: solve.map(|s| s.iterations).unwrap_or(0),
            status: solve.map(|s| s.status),
        });
        let h = period.min(scenario.duration - t);
        // as Plant::advance: RK4 steps of plant.dt, the last shortened
        let n = (h / plant.dt - 1e-9).ceil().max(1.0) as usize;
        let hs = h / n as f64;
        for _ in 0..n {
            plant.wind = wind.next(hs);
            state = plant.step(&state, &w, hs);
        }
    }
    health.rotor_clipped_steps = plant.clipped_steps;
    health.within_tilt_bound =
        !health.diverged && health.max_tilt <= settings.constraints.max_tilt + 1e-6;
    let positions: Vec<[f64; 3]> = trace
        .iter()
        .map(|r| [r.state[X], r.state[Y], r.state[Z]])
        .collect();
    let refs: Vec<[f64; 3]> = trace.iter().map(|r| r.reference.position).collect();
    let solves: Vec<f64> = trace
        .iter()
        .filter(|r| r.status.is_some())
        .map(|r| r.solve_time)
        .collect();
    let crit: Vec<f64> = trace
        .iter()
        .filter(|r| r.status.is_some())
        .map(|r| r.critical_path)
        .collect();
    let stepinfo = (scenario.name == "step" && !trace.is_empty()).then(|| {
        let t: Vec<f64> = trace.iter().map(|r| r.t).collect();
        let x: Vec<f64> = trace.iter().map(|r| r.state[X]).collect();
        stepinfo(
            &t,
            &x,
            x[x.len() - 1],
            scenario.initial_state[X],
            settings.sim.settling_threshold,
        )
    });
    let simulated_time = if health.diverged {
        trace.last().map(|r| r.t).unwrap_or(0.0)
    } else {
        scenario.duration
    };
    let samples: Vec<(f64, [f64; 3])> = trace
        .iter()
        .map(|r| r.t)
        .zip(positions.iter().copied())
        .collect();
    let goal = scenario.sample(scenario.duration).position;
    let obstacles = obstacle_metrics(&samples, &scenario.obstacles, goal);
    Run {
        obstacles,
        controller: controller.name().to_string(),
        scenario: scenario.name.clone(),
        period,
        metrics: Metrics {
            rmse: rmse(&positions, &refs),
            solve_time: time_stats(&solves),
            critical_path: time_stats(&crit),
            health,
            stepinfo,
            samples: trace.len(),
            simulated_time,
        },
        trace,
    }
}

//! The simulator with controllers written outside the crate: the plug-in
//! interface an MPC uses (period Ts = 50 ms, preview over the horizon) and a
//! multi-rate controller (outer 50 ms over inner 10 ms).

use std::time::Duration;

use dnmpc_runtime::controller::{ControlOutput, Controller, RateDivider, SolveInfo, SolveStatus};
use dnmpc_runtime::pid::AttitudePid;
use dnmpc_runtime::scenario::{RefSample, Reference, Scenario};
use dnmpc_runtime::settings::{Derived, Settings};
use dnmpc_runtime::simulate;
use dnmpc_runtime::state::{State, P, PHI, Q, THETA, W, Z};

/// Holds altitude with a PD on z; pretends to "solve" each step and reads a
/// 41-sample preview, as an MPC of horizon N = 40 would.
struct FakeMpc {
    ts: f64,
    n: usize,
    derived: Derived,
    m: f64,
    g: f64,
    preview: Vec<RefSample>,
    steps: u32,
}

impl Controller for FakeMpc {
    fn name(&self) -> &str {
        "fake-mpc"
    }
    fn period(&self) -> f64 {
        self.ts
    }
    fn reset(&mut self, _t0: f64, _state: &State) {
        self.steps = 0;
        self.preview.resize(self.n + 1, RefSample::default());
    }
    fn step(&mut self, t: f64, x: &State, reference: &dyn Reference) -> ControlOutput {
        reference.preview(t, self.ts, &mut self.preview);
        assert_eq!(
            self.preview[self.n],
            reference.sample(t + self.n as f64 * self.ts)
        );
        self.steps += 1;
        let ez = self.preview[0].position[2] - x[Z];
        let thrust = self.m * (self.g + 2.0 * ez - 2.5 * x[W]);
        ControlOutput {
            wrench: self.derived.clamp_to_box([thrust, 0.0, 0.0, 0.0]),
            solve: Some(SolveInfo {
                time: Duration::from_micros(100),
                critical_path: Duration::from_micros(60),
                iterations: 3,
                status: if self.steps == 5 {
                    SolveStatus::MaxIterations
                } else {
                    SolveStatus::Solved
                },
            }),
        }
    }
}

#[test]
fn an_mpc_style_controller_plugs_in() {
    let s = Settings::load(None, &["scenario.step.target=[0, 0, 5]".into()]).unwrap();
    let sc = Scenario::from_name("step", &s).unwrap();
    let mut c = FakeMpc {
        ts: s.mpc.ts,
        n: s.mpc.horizon as usize,
        derived: s.derived(),
        m: s.quadrotor.m,
        g: s.quadrotor.g,
        preview: Vec::new(),
        steps: 0,
    };
    let run = simulate(&s, &mut c, &sc);
    let m = &run.metrics;
    assert_eq!(m.samples, 200); // 10 s / 50 ms, as Table 4 counts 800 in 40 s
    assert_eq!(m.solve_time.count, 200);
    assert!((m.solve_time.mean_ms - 0.1).abs() < 1e-12);
    assert!((m.critical_path.mean_ms - 0.06).abs() < 1e-12);
    assert_eq!(m.health.failed_solves, 1);
    assert!(!m.health.diverged);
    let z_end = run.trace.last().unwrap().state[Z];
    assert!((z_end - 5.0).abs() < 0.01, "{z_end}");
}

/// Outer loop (altitude, "MPC") every 50 ms, inner attitude PID every 10 ms.
struct MultiRate {
    divider: RateDivider,
    roll: AttitudePid,
    pitch: AttitudePid,
    thrust: f64,
    derived: Derived,
    m: f64,
    g: f64,
}

impl Controller for MultiRate {
    fn name(&self) -> &str {
        "multi-rate"
    }
    fn period(&self) -> f64 {
        self.roll.gains.period
    }
    fn reset(&mut self, _t0: f64, _state: &State) {
        self.divider.reset();
        self.roll.reset();
        self.pitch.reset();
    }
    fn step(&mut self, t: f64, x: &State, reference: &dyn Reference) -> ControlOutput {
        let mut solve = None;
        if self.divider.tick() {
            let ez = reference.sample(t).position[2] - x[Z];
            self.thrust = self.m * (self.g + 2.0 * ez - 2.5 * x[W]);
            solve = Some(SolveInfo::default());
        }
        let mphi = self.roll.step(0.05, x[PHI], x[P]);
        let mtheta = self.pitch.step(0.0, x[THETA], x[Q]);
        ControlOutput {
            wrench: self.derived.clamp_to_box([self.thrust, mphi, mtheta, 0.0]),
            solve,
        }
    }
}

#[test]
fn multi_rate_outer_50ms_inner_10ms() {
    let s = Settings::default();
    let sc = Scenario::from_name("step", &s).unwrap();
    let d = s.derived();
    let mut c = MultiRate {
        divider: RateDivider::new(0.05, s.attitude_pid.period),
        roll: AttitudePid::new(s.attitude_pid.clone(), s.quadrotor.ixx, d.input_max[1]),
        pitch: AttitudePid::new(s.attitude_pid.clone(), s.quadrotor.iyy, d.input_max[2]),
        thrust: d.hover_thrust,
        derived: d,
        m: s.quadrotor.m,
        g: s.quadrotor.g,
    };
    let run = simulate(&s, &mut c, &sc);
    assert_eq!(run.metrics.samples, 1000);
    assert_eq!(run.metrics.solve_time.count, 200);
    // the inner PID holds the commanded roll of 0.05 rad
    let phi = run.trace.last().unwrap().state[PHI];
    assert!((phi - 0.05).abs() < 1e-3, "{phi}");
}

#[test]
fn the_printed_attitude_gains_are_an_option() {
    // documented unstable in the MPC-PID cascade; here only selectable
    let s = Settings::load(
        None,
        &["attitude_pid.kp=25".into(), "attitude_pid.kd=15".into()],
    )
    .unwrap();
    assert_eq!(
        s.attitude_pid.kp,
        dnmpc_runtime::settings::AttitudePidGains::PRINTED.kp
    );
    assert_eq!(
        s.attitude_pid.kd,
        dnmpc_runtime::settings::AttitudePidGains::PRINTED.kd
    );
}

//! `cargo bench -p dnmpc-runtime --bench solvers`: the generated solvers,
//! warm-started along a closed-loop run, converged mode (and CNMPC-F in
//! real-time mode), against Clarabel on the same condensed QPs.
//!
//! Each problem flies the paper's infinity references (40 s, 800 steps; the
//! climb from the ground to 4 m included) in closed loop on its own
//! prediction model: solve, apply the first input, shift. Criterion reports
//! the median time per solve; after it, a table gives the per-solve
//! distribution (median, 99th percentile, maximum) over five repetitions of
//! the run, the same of each step's fastest of the five (the solves without
//! the shared machine's interruptions), the solves of a run at the SQP
//! iteration limit and with more than 10 SQP iterations, and Clarabel's time
//! on the condensed QPs of the same run.

use std::time::{Duration, Instant};

use criterion::{black_box, Criterion};
use dnmpc_runtime::ocp::adapter::{self, Mode, OcpSolver};
use dnmpc_runtime::ocp::clarabel_qp::ClarabelQp;

const TS: f64 = 0.05;
const STEPS: usize = 800;

/// SPEC.md's values by parameter name, for one problem type.
fn spec(model: &str, name: &str) -> Option<f64> {
    let v = match name {
        "g" => 9.806,
        "m" => 0.65,
        "Ax" | "Ay" | "Az" | "Ar" => 10e-15,
        "Jr" => 4e-4,
        "Ixx" | "Iyy" => 7.5e-3,
        "Izz" => 1.3e-2,
        "ts" => TS,
        "gyro_p" => -1.0,
        "gyro_q" => 1.0,
        "T_min" => 3.18695,
        "T_max" => 9.56085,
        "M_max" => 0.295749,
        "Mpsi_max" => 0.041720,
        "tilt_max" | "theta_max" | "phi_max" => 0.2618,
        "c1" | "c2" => 1e4,
        "T_ref" | "q_psi" | "p_psi" => 0.0,
        // the rotor rows' constants (the rows are off by default)
        "b" | "l" | "d_m" | "w2_max" => 1.0,
        _ => match (model, name) {
            ("Z", "q_z" | "p_z") | ("MPC-PID", "q_x" | "q_y" | "q_z" | "p_x" | "p_y" | "p_z") => {
                10.0
            }
            ("Z", "r_T") | ("MPC-PID", "r_T" | "r_phi" | "r_theta") => 0.09,
            ("X", "q_x" | "p_x") | ("Y", "q_y" | "p_y") => 35.0,
            ("X", "r_theta") | ("Y", "r_phi") => 50.0,
            ("roll", "q_phi" | "p_phi") | ("pitch", "q_theta" | "p_theta") => 200.0,
            ("roll" | "pitch", "r_M") => 20.0,
            ("CNMPC-R", "q_x" | "q_y" | "p_x" | "p_y") => 5.0,
            ("CNMPC-R", "q_z" | "p_z") => 80.0,
            ("CNMPC-R", "r_T") => 0.1,
            ("CNMPC-R", "r_Mphi" | "r_Mtheta") => 7.0,
            ("CNMPC-F", "q_x" | "q_y" | "p_x" | "p_y") => 15.0,
            ("CNMPC-F", "q_z" | "p_z") => 150.0,
            ("CNMPC-F", "r_T") => 0.5,
            ("CNMPC-F", "r_Mphi" | "r_Mtheta") => 8.0,
            ("CNMPC-F", "r_Mpsi") => 0.01,
            _ => return None,
        },
    };
    Some(v)
}

/// The infinity scenario's reference of a state name at time t (SPEC.md);
/// the attitude agents track a pitch/roll profile of the size the X and Y
/// agents plan.
fn reference(state: &str, t: f64) -> f64 {
    use std::f64::consts::PI;
    match state {
        "x" => 4.0 * (2.0 * PI * t / 20.0).sin(),
        "y" => 2.0 * (4.0 * PI * t / 20.0).sin(),
        "z" => 4.0,
        "phi" | "theta" => 0.2 * (2.0 * PI * t / 4.0).sin(),
        _ => 0.0,
    }
}

/// One closed-loop run of a problem on its own prediction model.
struct Loop {
    solver: Box<dyn OcpSolver>,
    x: Vec<f64>,
    reference: Vec<f64>,
    stage: Vec<f64>,
    next: Vec<f64>,
    step: usize,
}

impl Loop {
    fn new(model: &str, mode: Mode) -> Self {
        let lookup = |name: &str| spec(model, name);
        let mut solver = adapter::by_name(model, &lookup).expect("a generated solver");
        solver.set_mode(mode);
        let info = solver.info();
        let mut x = vec![0.0; info.nx];
        // The attitude agents start level; the others on the ground at rest.
        let _ = &mut x;
        let stage = match info.nsp {
            // X and Y: the hover thrust plan; CNMPC-F: wT = 0.
            1 if info.states.contains(&"U") || info.states.contains(&"V") => {
                vec![0.65 * 9.806; info.n]
            }
            k => vec![0.0; info.n * k],
        };
        Loop {
            x,
            reference: vec![0.0; (info.n + 1) * info.ny],
            next: vec![0.0; info.nx],
            stage,
            solver,
            step: 0,
        }
    }

    /// Restarts the run (cold solver, initial state).
    fn restart(&mut self) {
        self.solver.reset();
        self.x.fill(0.0);
        self.step = 0;
    }

    /// Prepares the next step's reference; returns false at the end of the run.
    fn prepare(&mut self) -> bool {
        if self.step == STEPS {
            return false;
        }
        let info = self.solver.info();
        let t = self.step as f64 * TS;
        for k in 0..=info.n {
            for (i, &s) in info.outputs.iter().enumerate() {
                self.reference[k * info.ny + i] = reference(info.states[s], t + k as f64 * TS);
            }
        }
        true
    }

    /// Solves the prepared step and applies the first input; returns the
    /// solve's wall time and report.
    fn solve_and_apply(&mut self) -> (Duration, adapter::Report) {
        let info = self.solver.info();
        let clock = Instant::now();
        let report = self
            .solver
            .solve(black_box(&self.x), &self.reference, &self.stage);
        let elapsed = clock.elapsed();
        black_box(&report);
        let u0 = self.solver.inputs()[..info.nu].to_vec();
        self.solver
            .discrete(&self.x, &u0, &self.stage[..info.nsp], &mut self.next);
        self.x.copy_from_slice(&self.next);
        self.step += 1;
        (elapsed, report)
    }

    /// Times `iters` consecutive closed-loop solves (restarting at the end).
    fn time(&mut self, iters: u64) -> Duration {
        let mut total = Duration::ZERO;
        for _ in 0..iters {
            if !self.prepare() {
                self.restart();
                self.prepare();
            }
            total += self.solve_and_apply().0;
        }
        total
    }
}

const MODELS: [&str; 8] = [
    "Z", "X", "Y", "roll", "pitch", "CNMPC-R", "CNMPC-F", "MPC-PID",
];

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// Per-solve distribution over five runs, then (in a sixth run, so that its
/// cache traffic does not reach the timed solves) Clarabel on every 20th
/// condensed QP. The runs are identical (a cold solver from the same state),
/// so each step's minimum over the five is its solve time without the
/// machine's interruptions (a shared machine's other work lands in a few
/// solves and lifts the raw 99th percentile of the microsecond solves);
/// both distributions are printed.
fn distribution(model: &str, mode: Mode) {
    let mut lp = Loop::new(model, mode);
    let mut times = Vec::with_capacity(5 * STEPS);
    let mut fastest = vec![f64::INFINITY; STEPS];
    let mut clarabel = Vec::new();
    // SQP iterations of the first run (the runs are identical).
    let (mut at_limit, mut long) = (0, 0);
    for rep in 0..6 {
        lp.restart();
        while lp.prepare() {
            let step = lp.step;
            let (time, report) = lp.solve_and_apply();
            let t = time.as_secs_f64() * 1e6;
            if rep == 0 && mode == Mode::Converged {
                at_limit += usize::from(report.status == adapter::Status::MaxIterations);
                long += usize::from(report.sqp_iterations > 10);
            }
            if rep < 5 {
                times.push(t);
                fastest[step] = fastest[step].min(t);
            }
            if rep == 5 && step.is_multiple_of(20) && mode == Mode::Converged {
                let (qp, _, _) = lp.solver.condensed_qp();
                let problem = ClarabelQp::new(&qp);
                let clock = Instant::now();
                black_box(problem.solve());
                clarabel.push(clock.elapsed().as_secs_f64() * 1e6);
            }
        }
    }
    times.sort_by(f64::total_cmp);
    let med = percentile(&times, 0.5);
    let p99 = percentile(&times, 0.99);
    let max = times[times.len() - 1];
    fastest.sort_by(f64::total_cmp);
    let (fmed, fp99) = (percentile(&fastest, 0.5), percentile(&fastest, 0.99));
    let cl = if clarabel.is_empty() {
        "-".to_string()
    } else {
        clarabel.sort_by(f64::total_cmp);
        format!("{:9.1}", percentile(&clarabel, 0.5))
    };
    println!(
        "{:<10} {:<10} {:>10.2} {:>10.2} {:>10.2} {:>8.2}   {:>10.2} {:>10.2} {:>8.2}   {:>5} {:>5}   {}",
        model,
        if mode == Mode::Converged {
            "converged"
        } else {
            "real-time"
        },
        med,
        p99,
        max,
        p99 / med,
        fmed,
        fp99,
        fp99 / fmed,
        at_limit,
        long,
        cl
    );
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .configure_from_args();
    let mut group = c.benchmark_group("closed-loop solve");
    for model in MODELS {
        let mut lp = Loop::new(model, Mode::Converged);
        group.bench_function(format!("{model} converged"), |b| {
            b.iter_custom(|iters| lp.time(iters))
        });
    }
    let mut lp = Loop::new("CNMPC-F", Mode::RealTime);
    group.bench_function("CNMPC-F real-time", |b| {
        b.iter_custom(|iters| lp.time(iters))
    });
    group.finish();
    c.final_summary();

    println!();
    println!("Per-solve distribution over 5 closed-loop runs of 800 steps (microseconds):");
    println!(
        "{:<10} {:<10} {:>10} {:>10} {:>10} {:>8}   {:>10} {:>10} {:>8}   {:>5} {:>5}   Clarabel, same condensed QP (median)",
        "problem", "mode", "median", "p99", "max", "p99/med", "min5 med", "min5 p99", "ratio", "limit", ">10"
    );
    println!("(min5: each step's fastest of the five runs; limit, >10: solves of a run at the SQP iteration limit, with more than 10 SQP iterations)");
    for model in MODELS {
        distribution(model, Mode::Converged);
    }
    distribution("CNMPC-F", Mode::RealTime);
}

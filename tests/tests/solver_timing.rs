//! Solve times along warm-started closed-loop runs (median, 99th percentile,
//! maximum per solve). Ignored by default: run in release mode,
//!   cargo test -p dnmpc-tests --release --test solver_timing -- --ignored --nocapture
#![allow(clippy::needless_range_loop, clippy::reversed_empty_ranges)]
mod common;

use common::{cnmpc_r, nl2, roll_agent, x_agent, z_agent};
use std::f64::consts::PI;
use std::time::Instant;

fn stats(label: &str, mut t: Vec<f64>, iters: (usize, usize)) {
    t.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    let n = t.len();
    let med = t[n / 2];
    let p99 = t[(n * 99) / 100];
    let max = t[n - 1];
    println!(
        "{label:<28} median {med:9.2} us  p99 {p99:9.2} us  max {max:9.2} us  ({n} solves, mean {:.2} SQP / {:.2} QP it.)",
        iters.0 as f64 / n as f64,
        iters.1 as f64 / n as f64
    );
}

macro_rules! timed_loop {
    ($m:ident, $label:expr, $mode:expr, $steps:expr, $x0:expr, $refn:expr, $stagefn:expr) => {{
        use $m::*;
        let mut options = Options {
            mode: $mode,
            ..default_options()
        };
        if let Some(r) = std::env::var("REUSE").ok().and_then(|v| v.parse().ok()) {
            options.hessian_reuse_step = r;
        }
        let mut solver = Solver::boxed(Params::default(), options);
        let mut x: [f64; NX] = $x0;
        let mut times = Vec::with_capacity($steps);
        let mut reference = [[0.0; NY]; N + 1];
        let mut stage = [[0.0; NSP]; N];
        let (mut sqp, mut qp, mut bad) = (0, 0, 0);
        for t in 0..$steps {
            for k in 0..=N {
                reference[k] = $refn(t + k);
            }
            for k in 0..N {
                stage[k] = $stagefn(t + k);
            }
            let t0 = Instant::now();
            let rep = solver.solve(&x, &reference, &stage);
            let dt = t0.elapsed().as_secs_f64() * 1e6;
            if t >= 5 {
                times.push(dt);
            }
            sqp += rep.sqp_iterations;
            qp += rep.qp_iterations;
            if $mode == Mode::Converged && rep.status != Status::Converged {
                bad += 1;
            }
            x = discrete(&x, &solver.inputs()[0], &stage[0], &Params::default());
        }
        stats($label, times, (sqp, qp));
        assert_eq!(bad, 0, "{}: {bad} solves not converged", $label);
    }};
}

#[test]
#[ignore]
fn closed_loop_solve_times() {
    {
        let ts = common::TS;
        let inf_x = move |t: usize| 4.0 * (2.0 * PI * t as f64 * ts / 20.0).sin();
        let inf_y = move |t: usize| 2.0 * (4.0 * PI * t as f64 * ts / 20.0).sin();
        for (mode_c, label) in [(true, "converged"), (false, "real-time")] {
            println!("--- {label} ---");
            let zm = if mode_c {
                z_agent::Mode::Converged
            } else {
                z_agent::Mode::RealTime
            };
            timed_loop!(
                z_agent,
                "Z agent (2x1, N=40)",
                zm,
                800,
                [0.0, 0.0],
                |_t| [4.0],
                |_t| []
            );
            let xm = if mode_c {
                x_agent::Mode::Converged
            } else {
                x_agent::Mode::RealTime
            };
            timed_loop!(
                x_agent,
                "X agent (2x1, N=40)",
                xm,
                800,
                [0.0, 0.0],
                |t| [inf_x(t)],
                |t: usize| [6.3739 + 0.5 * (t as f64 * 0.05).sin()]
            );
            let rm = if mode_c {
                roll_agent::Mode::Converged
            } else {
                roll_agent::Mode::RealTime
            };
            timed_loop!(
                roll_agent,
                "roll agent (2x1, N=40)",
                rm,
                800,
                [0.0, 0.0],
                |t: usize| [0.3 * (2.0 * PI * t as f64 * ts / 4.0).sin()],
                |_t| []
            );
            let nm = if mode_c {
                nl2::Mode::Converged
            } else {
                nl2::Mode::RealTime
            };
            timed_loop!(
                nl2,
                "nl2 (2x2, N=20)",
                nm,
                800,
                [0.0, 0.0],
                |t: usize| [if t % 60 < 30 { 1.5 } else { -1.0 }],
                |_t| []
            );
            let cm = if mode_c {
                cnmpc_r::Mode::Converged
            } else {
                cnmpc_r::Mode::RealTime
            };
            timed_loop!(
                cnmpc_r,
                "CNMPC-R (10x3, N=40)",
                cm,
                400,
                [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                |t| [inf_x(t), inf_y(t), 4.0],
                |_t| []
            );
        }
    }
}

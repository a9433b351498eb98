//! Embedding one generated solver in your own program: the Z agent (altitude
//! from thrust, the paper's (16a)-(16b)) holds a quadrotor's altitude, with
//! nothing of the dnmpc runtime. Everything the solver needs is in the
//! generated module; it allocates nothing and uses `core` only, so the same
//! code runs in `no_std` flight software.
//!
//! Run with `cargo run --release -p dnmpc-generated --example embed_z_agent`.

use dnmpc_generated::z_agent::{self, Mode, Options, Params, Status, N, NY};

fn main() {
    // Set-up: the parameters come from your configuration (here, SPEC.md's).
    let params = Params {
        g: 9.806,
        m: 0.65,
        Az: 1e-14,
        ts: 0.05,
        q_z: 10.0,
        p_z: 10.0,
        r_T: 0.09,
        T_ref: 0.0,
        T_min: 3.18695,
        T_max: 9.56085,
    };
    let options = Options {
        mode: Mode::Converged,
        ..z_agent::default_options()
    };
    let mut agent = z_agent::ZAgent::new(params, options);

    // The control loop: measure, solve, apply the first input.
    let mut x = [0.0, 0.0]; // z, W: on the ground, at rest
    let reference = [[4.0; NY]; N + 1]; // climb to 4 m
    for step in 0..100 {
        let report = agent.solve(&x, &reference, &[[0.0]; N]);
        if report.status != Status::Converged {
            // A failed solve is a status: fall back (here, hover thrust).
            eprintln!("step {step}: {:?}", report.status);
        }
        let thrust = agent.inputs()[0];
        // Your plant would go here; the prediction model stands in for it.
        x = z_agent::discrete(&x, &thrust, &[0.0], &params);
        if step % 10 == 0 {
            println!(
                "t = {:4.2} s  z = {:6.3} m  W = {:6.3} m/s  T = {:6.3} N  ({} SQP, {} QP iterations)",
                step as f64 * params.ts,
                x[0],
                x[1],
                thrust[0],
                report.sqp_iterations,
                report.qp_iterations
            );
        }
    }
}

//! Embedding CNMPC-F (the full quadrotor model (4), 12 states, 4 inputs,
//! N = 40) in memory the program owns: the solver lives in a `static`,
//! set up in place, so neither the stack nor a heap holds it. This is how
//! flight software without an allocator keeps a solver of this size
//! (`cnmpc_f::SOLVER_BYTES`).
//!
//! Run with `cargo run --release -p dnmpc-generated --example embed_cnmpc_f`.

use dnmpc_generated::cnmpc_f::{self, CnmpcF, Params, Status, N, NY, PARAM_NAMES};
use dnmpc_solver::Storage;

/// The solver's memory: a zero-initialised static (`.bss`), handed out once.
static SOLVER: Storage<CnmpcF> = Storage::new();

/// SPEC.md's values for CNMPC-F by parameter name.
fn spec(name: &str) -> f64 {
    match name {
        "g" => 9.806,
        "m" => 0.65,
        "Ax" | "Ay" | "Az" | "Ar" => 10e-15,
        "Jr" => 4e-4,
        "Ixx" | "Iyy" => 7.5e-3,
        "Izz" => 1.3e-2,
        "gyro_p" => -1.0,
        "gyro_q" => 1.0,
        "ts" => 0.05,
        "q_x" | "q_y" | "p_x" | "p_y" => 15.0,
        "q_z" | "p_z" => 150.0,
        "r_T" => 0.5,
        "r_Mphi" | "r_Mtheta" => 8.0,
        "r_Mpsi" => 0.01,
        "T_min" => 3.18695,
        "T_max" => 9.56085,
        "M_max" => 0.295749,
        "Mpsi_max" => 0.041720,
        "tilt_max" => 0.2618,
        "c1" | "c2" => 1e4,
        // the yaw weight and the thrust reference; the per-rotor rows' constants
        // (those rows are off by default)
        _ => 0.0,
    }
}

fn main() {
    let mut values = [0.0; cnmpc_f::NP];
    for (v, name) in values.iter_mut().zip(PARAM_NAMES) {
        *v = spec(name);
    }
    let Some(params) = Params::from_slice(&values) else {
        eprintln!("wrong number of parameters");
        return;
    };
    let Some(slot) = SOLVER.take() else {
        eprintln!("the solver's storage is already in use");
        return;
    };
    let solver = CnmpcF::init_in(
        slot,
        params,
        cnmpc_f::ocp_data(&params),
        cnmpc_f::default_options(),
    );
    println!(
        "CNMPC-F's solver: {} bytes in static memory",
        cnmpc_f::SOLVER_BYTES
    );

    // Climb from the ground to (1, 1, 2) m; the prediction model stands in
    // for the vehicle, the rotor-speed stage parameter wT held at 0.
    let mut x = [0.0; cnmpc_f::NX];
    let mut reference = [[0.0; NY]; N + 1];
    for r in reference.iter_mut() {
        *r = [1.0, 1.0, 2.0, 0.0]; // x, y, z, psi
    }
    let stage = [[0.0; cnmpc_f::NSP]; N];
    for step in 0..60 {
        let report = solver.solve(&x, &reference, &stage);
        if report.status != Status::Converged {
            // A failed solve is a status: here the last iterate is applied.
            eprintln!("step {step}: {:?}", report.status);
        }
        let u = solver.inputs()[0];
        x = cnmpc_f::discrete(&x, &u, &stage[0], &params);
        if step % 10 == 0 {
            println!(
                "t = {:4.2} s  x = {:6.3}  y = {:6.3}  z = {:6.3} m  T = {:6.3} N  ({} SQP iterations)",
                step as f64 * 0.05,
                x[0],
                x[1],
                x[2],
                u[0],
                report.sqp_iterations
            );
        }
    }
}

//! The per-rotor input set as the generated CNMPC-F and CNMPC-R declare it:
//! their input-constraint rows are the plant's inverse of the allocation
//! (5), and a converged solve with active rotor rows satisfies the KKT
//! conditions (stationarity <= 1e-8) with nonzero rotor-row multipliers.

use dnmpc_generated::{cnmpc_f, cnmpc_r};
use dnmpc_runtime::plant::Plant;
use dnmpc_runtime::settings::Settings;

fn settings() -> Settings {
    Settings::default()
        .with("constraints.input_set", "per-rotor")
        .expect("per-rotor")
}

/// Parameter values by name: the paper's plant, SPEC's weights of the
/// configurations, the literal box (the set's bounding box, as the
/// controllers use it).
fn lookup(name: &str) -> f64 {
    let s = settings();
    let d = s.derived();
    let q = &s.quadrotor;
    match name {
        "g" => q.g,
        "m" => q.m,
        "Ax" => q.ax,
        "Ay" => q.ay,
        "Az" => q.az,
        "Ar" => q.ar,
        "Jr" => q.jr,
        "Ixx" => q.ixx,
        "Iyy" => q.iyy,
        "Izz" => q.izz,
        "gyro_p" => -1.0,
        "gyro_q" => 1.0,
        "ts" => s.mpc.ts,
        "T_ref" | "q_psi" | "p_psi" => 0.0,
        "T_min" => d.input_min[0],
        "T_max" => d.input_max[0],
        "M_max" => d.input_max[1],
        "Mpsi_max" => d.input_max[3],
        "tilt_max" => s.constraints.max_tilt,
        "c1" => s.constraints.slack_c1,
        "c2" => s.constraints.slack_c2,
        "b" => d.b,
        "l" => q.l,
        "d_m" => d.d,
        "w2_max" => d.w_max * d.w_max,
        "q_x" | "q_y" | "p_x" | "p_y" => 5.0,
        "q_z" | "p_z" => 80.0,
        "r_T" => 0.1,
        "r_Mphi" | "r_Mtheta" => 7.0,
        "r_Mpsi" => 0.01,
        other => panic!("no value for {other}"),
    }
}

#[test]
fn generated_rows_are_the_inverse_allocation() {
    let s = settings();
    let plant = Plant::new(&s);
    let set = plant.allocation.per_rotor_constraints(plant.derived.w_max);
    let pf = cnmpc_f::Params::from_slice(&cnmpc_f::PARAM_NAMES.map(lookup)).expect("params");
    let pr = cnmpc_r::Params::from_slice(&cnmpc_r::PARAM_NAMES.map(lookup)).expect("params");
    let f = cnmpc_f::input_constraints(&pf);
    let r = cnmpc_r::input_constraints(&pr);
    assert_eq!(
        cnmpc_f::INPUT_CONSTRAINT_NAMES,
        ["w1_sq", "w2_sq", "w3_sq", "w4_sq"]
    );
    assert_eq!(
        cnmpc_r::INPUT_CONSTRAINT_NAMES,
        ["w1_sq", "w2_sq", "w3_sq", "w4_sq"]
    );
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
    for i in 0..4 {
        for j in 0..4 {
            assert!(
                close(f.rows[i][j], set.rows[i][j]),
                "CNMPC-F row {i} col {j}"
            );
        }
        // CNMPC-R: T, Mphi, Mtheta (Mpsi = 0)
        for j in 0..3 {
            assert!(
                close(r.rows[i][j], set.rows[i][j]),
                "CNMPC-R row {i} col {j}"
            );
        }
        for c in [&f.offset, &r.offset] {
            assert_eq!(c[i], 0.0);
        }
        for (lo, hi) in [(f.lower[i], f.upper[i]), (r.lower[i], r.upper[i])] {
            assert_eq!(lo, set.lower[i]);
            assert!(close(hi, set.upper[i]));
        }
    }
    // off by default
    let df = cnmpc_f::ocp_data(&pf);
    let dr = cnmpc_r::ocp_data(&pr);
    assert!(df.ic_lb.iter().chain(&df.ic_ub).all(|v| v.is_infinite()));
    assert!(dr.ic_lb.iter().chain(&dr.ic_ub).all(|v| v.is_infinite()));
}

/// From rest on the ground with the target 4 m up and 5 m ahead, the climb
/// saturates the rotors: converged, stationarity <= 1e-8 with the rotor rows'
/// multipliers, and the plan holds every rotor in [0, w_max].
#[test]
fn converged_solve_with_active_rotor_rows_is_a_kkt_point() {
    {
        let p = cnmpc_r::Params::from_slice(&cnmpc_r::PARAM_NAMES.map(lookup)).expect("params");
        let mut data = cnmpc_r::ocp_data(&p);
        let ic = cnmpc_r::input_constraints(&p);
        let w2 = lookup("w2_max");
        data.ic_lb = ic.lower;
        data.ic_ub = ic.upper;
        // the controller's split of the degenerate vertices (Mpsi = 0)
        data.ic_lb[3] += 1e-6 * w2;
        data.ic_ub[3] -= 1e-6 * w2;
        let mut solver = cnmpc_r::Solver::boxed_with_data(
            p,
            data,
            cnmpc_r::Options {
                max_sqp_iterations: 200,
                ..cnmpc_r::default_options()
            },
        );
        let x0 = [0.0; cnmpc_r::NX];
        let reference = [[5.0, 0.0, 4.0]; cnmpc_r::N + 1];
        let stage = [[0.0; cnmpc_r::NSP]; cnmpc_r::N];
        let report = solver.solve(&x0, &reference, &stage);
        assert_eq!(report.status, cnmpc_r::Status::Converged, "{report:?}");
        assert!(report.stationarity <= 1e-8, "{report:?}");
        assert!(report.primal_feasibility <= 1e-8, "{report:?}");
        assert!(report.complementarity <= 1e-8, "{report:?}");
        let active = solver
            .input_constraint_multipliers()
            .iter()
            .flatten()
            .filter(|l| l.abs() > 1e-9)
            .count();
        assert!(active > 0, "no rotor row active: {report:?}");
        for u in solver.inputs() {
            for j in 0..4 {
                let c: f64 = ic.rows[j].iter().zip(u).map(|(a, b)| a * b).sum();
                assert!(c >= data.ic_lb[j] - 1e-8 && c <= data.ic_ub[j] + 1e-8);
            }
        }
        eprintln!("CNMPC-R: {report:?}, {active} rotor multipliers");
    }
}

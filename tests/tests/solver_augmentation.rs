//! The working-set augmentation (`Options::working_set_augmentation`) is
//! factored by the Riccati recursion with its terms in the stage blocks;
//! `Solver::augmented_factors` factors the same H + sum_W rho_i a_i a_i'
//! also densely from the explicit matrix. The two agree (1/D, the solve of
//! H_aug x = b, whether H_aug is positive definite) on CNMPC-F's own QPs
//! along a closed loop, soft and hard tilt rows and the per-rotor input
//! rows, and on random QPs of
//! models with plain state bounds and with nonlinear and mixed path
//! constraints, with boxes and state-bound rows in the working set.
#![allow(clippy::needless_range_loop)]

mod common;

use common::Rng;
use dnmpc_solver::{AugmentedFactors, FactorSolve};

dnmpc_codegen_macro::ocp! {
    /// A point mass in the plane with quadratic drag and plain speed bounds.
    name: Plain,
    states: [px, py, vx, vy],
    inputs: [ax, ay],
    params: [ts, kd, v_max],
    dynamics: {
        d(px)/dt = vx;
        d(py)/dt = vy;
        d(vx)/dt = ax - kd * vx * vx * vy;
        d(vy)/dt = ay + kd * vx * vy;
    },
    discretization: euler(ts),
    horizon: 15,
    hessian: exact,
    outputs: [px, py],
    cost: { q: [1.0, 1.0], r: [0.01, 0.01], p: [5.0, 5.0] },
    bounds: { ax: [-2.0, 2.0], ay: [-2.0, 2.0], vx: [-v_max, v_max], vy: [-v_max, v_max] },
}

dnmpc_codegen_macro::ocp! {
    /// The same mass with a power limit (a row in x and u) and a curved ceiling.
    name: Rows,
    states: [px, py, vx, vy],
    inputs: [ax, ay],
    params: [ts, kd, p_max, y_max],
    dynamics: {
        d(px)/dt = vx;
        d(py)/dt = vy;
        d(vx)/dt = ax - kd * vx * vx * vy;
        d(vy)/dt = ay + kd * vx * vy;
    },
    discretization: euler(ts),
    horizon: 15,
    hessian: exact,
    outputs: [px, py],
    cost: { q: [1.0, 1.0], r: [0.01, 0.01], p: [5.0, 5.0] },
    bounds: { ax: [-2.0, 2.0], ay: [-2.0, 2.0] },
    constraints: {
        /// Mechanical power per unit mass.
        power: [-p_max, p_max] = ax * vx + ay * vy,
        /// A ceiling that bends down away from px = 0.
        ceiling: [-100.0, y_max] = py + 0.2 * px * px,
    },
}

/// max_v |a_v - b_v| / max_v |b_v|.
fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// What the checks saw: cases compared, cases with boxes / state-bound rows
/// augmented, cases where both factors found H_aug indefinite.
#[derive(Default, Debug)]
struct Seen {
    compared: usize,
    boxes: usize,
    rows: usize,
    /// Cases with input-constraint rows augmented.
    inputs: usize,
    indefinite: usize,
    /// Largest relative difference of 1/D or of the solutions.
    worst: f64,
    /// Largest backward error.
    backward: f64,
}

/// The two factors agree: both or neither positive definite; 1/D and
/// H_aug^{-1} b the same to `tol` (round-off times the conditioning), each
/// solve backward stable.
fn agree<const NV: usize>(f: &AugmentedFactors<NV>, seen: &mut Seen, tol: f64, what: &str) {
    let check = |s: &FactorSolve<NV>, by: &str| {
        assert!(
            s.backward_error <= 1e-13,
            "{what}: {by} backward error {:e}",
            s.backward_error
        );
    };
    match (&f.riccati, &f.dense) {
        (Some(r), Some(d)) => {
            check(r, "stage recursion");
            check(d, "dense");
            let ed = rel_diff(&r.dinv, &d.dinv);
            let ex = rel_diff(&r.x, &d.x);
            assert!(ed <= tol, "{what}: 1/D differ by {ed:e}");
            assert!(ex <= tol, "{what}: solutions differ by {ex:e}");
            seen.compared += 1;
            seen.worst = seen.worst.max(ed).max(ex);
            seen.backward = seen.backward.max(r.backward_error).max(d.backward_error);
            if f.members > f.rows + f.input_rows {
                seen.boxes += 1;
            }
            if f.rows > 0 {
                seen.rows += 1;
            }
            if f.input_rows > 0 {
                seen.inputs += 1;
            }
        }
        (None, None) => seen.indefinite += 1,
        _ => panic!(
            "{what}: one factor positive definite, the other not: {:?} / {:?}",
            f.riccati.is_some(),
            f.dense.is_some()
        ),
    }
}

/// CNMPC-F (the generated module) along a closed loop: a climb to 2 m and a
/// 3 m step sideways, 40 solves, tilt rows soft (the defaults) and hard, and
/// soft with the per-rotor rows `0 <= w_i^2 <= w_max^2` on inside the
/// literal box (SPEC.md); every solve's linearisation and working set
/// checked on a copy of the solver.
#[test]
fn cnmpc_f_augmented_factor_by_stages_is_the_dense_one() {
    use dnmpc_generated::cnmpc_f::*;
    // The runtime's defaults, the rotor rows' constants included (off until set).
    let p = common::cnmpc_f_params();
    let mut rng = Rng::new(14);
    let mut seen = Seen::default();
    let mut rotor_seen = Seen::default();
    for (hard, rotor) in [(false, false), (true, false), (false, true)] {
        let mut solver = Solver::boxed(p, default_options());
        let mut d = *solver.data();
        if hard {
            d.soft = [false; NSB];
        }
        if rotor {
            d.u_lb = [0.0, -0.739372, -0.739372, -0.417201];
            d.u_ub = [12.7478, 0.739372, 0.739372, 0.417201];
            d.ic_lb = [0.0; NIC];
            d.ic_ub = [p.w2_max; NIC];
        }
        solver.set_data(d);
        let mut x = [0.0; NX];
        let stage = [[0.0; NSP]; N];
        for step in 0..40 {
            let target = if step < 15 {
                [0.0, 0.0, 2.0, 0.0]
            } else {
                [3.0, -1.0, 2.0, 0.0]
            };
            let reference = [target; N + 1];
            let _ = solver.solve(&x, &reference, &stage);
            let b: [f64; NV] = core::array::from_fn(|_| rng.uniform(-1.0, 1.0));
            let mut copy = solver.clone_boxed();
            let f = copy
                .augmented_factors(&b)
                .expect("general path, augmentation on");
            // The rotor rows' normals (entries up to 1/(4 d) ~ 3e4) make
            // H_aug worse conditioned: the same backward error, a looser
            // forward agreement.
            let (seen, tol) = if rotor {
                (&mut rotor_seen, 1e-8)
            } else {
                (&mut seen, 1e-10)
            };
            agree(
                &f,
                seen,
                tol,
                &format!("hard {hard}, rotor rows {rotor}, step {step}"),
            );
            x = discrete(&x, &solver.inputs()[0], &stage[0], &p);
        }
    }
    println!("CNMPC-F: {seen:?}; with the rotor rows: {rotor_seen:?}");
    assert!(
        seen.compared >= 60 && seen.boxes >= 20 && seen.rows >= 5,
        "{seen:?}"
    );
    assert!(
        rotor_seen.compared >= 20 && rotor_seen.inputs >= 5,
        "{rotor_seen:?}"
    );
}

/// Random QPs of `Plain` (plain state bounds) and `Rows` (nonlinear path
/// constraints, a mixed row): random start, reference, initial guess and
/// augmentation scale; one real-time QP, then its linearisation and working
/// set checked.
#[test]
fn random_augmented_factors_by_stages_are_the_dense_ones() {
    let mut rng = Rng::new(16);
    let mut seen = [Seen::default(), Seen::default()];
    for case in 0..60 {
        let sigma = 10f64.powf(rng.uniform(-1.0, 1.0));
        let x0: [f64; 4] =
            core::array::from_fn(|i| rng.uniform(-1.0, 1.0) * if i < 2 { 2.0 } else { 1.5 });
        let target = [rng.uniform(-4.0, 4.0), rng.uniform(-4.0, 4.0)];
        let guess: Vec<[f64; 2]> = (0..15)
            .map(|_| [rng.uniform(-2.5, 2.5), rng.uniform(-2.5, 2.5)])
            .collect();
        let ts = rng.uniform(0.05, 0.2);
        let kd = rng.uniform(0.1, 0.6);
        if case % 2 == 0 {
            use plain::*;
            let opts = Options {
                mode: Mode::RealTime,
                exact_hessian_after: 0,
                working_set_augmentation: sigma,
                ..default_options()
            };
            let mut s = Solver::boxed(
                Params {
                    ts,
                    kd,
                    v_max: rng.uniform(0.3, 1.0),
                },
                opts,
            );
            s.set_initial_guess(&core::array::from_fn(|k| guess[k]));
            let _ = s.solve(&x0, &[target; N + 1], &[[0.0; NSP]; N]);
            let b: [f64; NV] = core::array::from_fn(|_| rng.uniform(-1.0, 1.0));
            let f = s.augmented_factors(&b).expect("augmentation on");
            agree(&f, &mut seen[0], 1e-10, &format!("plain, case {case}"));
        } else {
            use rows::*;
            let opts = Options {
                mode: Mode::RealTime,
                exact_hessian_after: 0,
                working_set_augmentation: sigma,
                ..default_options()
            };
            let params = Params {
                ts,
                kd,
                p_max: rng.uniform(0.3, 1.5),
                y_max: rng.uniform(0.5, 2.0),
            };
            let mut s = Solver::boxed(params, opts);
            s.set_initial_guess(&core::array::from_fn(|k| guess[k]));
            let _ = s.solve(&x0, &[target; N + 1], &[[0.0; NSP]; N]);
            let b: [f64; NV] = core::array::from_fn(|_| rng.uniform(-1.0, 1.0));
            let f = s.augmented_factors(&b).expect("augmentation on");
            agree(&f, &mut seen[1], 1e-10, &format!("rows, case {case}"));
        }
    }
    println!(
        "plain bounds: {:?}; path constraints: {:?}",
        seen[0], seen[1]
    );
    for s in &seen {
        assert!(s.compared >= 15 && s.boxes >= 5 && s.rows >= 5, "{s:?}");
    }
}

//! The exact condensed Hessian (`Options::exact_hessian`), condensed by the
//! backward recursion of the solver's `stage_hessians`, is the Hessian of
//! the single-shooting cost J(u): central differences of the solver's own
//! condensed gradient, column by column, on the generated CNMPC-R (10
//! states, 3 inputs, N = 40) at a point where it is positive definite and
//! Gauss-Newton's differs. (The quadrotor models' exact Hessians are
//! indefinite wherever the residuals are sizeable: the thrust-tilt coupling,
//! and for CNMPC-F the free yaw; the projected and unprojected paths share
//! this recursion.)
#![allow(clippy::needless_range_loop)]
mod common;

use dnmpc_generated::cnmpc_r::*;

/// SPEC's CNMPC-R values (Table 1, the default weights and input box).
fn params() -> Params {
    Params {
        g: 9.806,
        m: 0.65,
        Ax: 1e-14,
        Ay: 1e-14,
        Az: 1e-14,
        Ar: 1e-14,
        Ixx: 7.5e-3,
        Iyy: 7.5e-3,
        ts: 0.05,
        q_x: 15.0,
        q_y: 15.0,
        q_z: 150.0,
        p_x: 15.0,
        p_y: 15.0,
        p_z: 150.0,
        r_T: 0.5,
        r_Mphi: 8.0,
        r_Mtheta: 8.0,
        T_ref: 0.0,
        T_min: 3.18695,
        T_max: 9.56085,
        M_max: 0.295749,
        tilt_max: 0.2618,
        c1: 1e4,
        c2: 1e4,
        // the rotor rows (off by default)
        b: 1.0,
        l: 1.0,
        w2_max: 1.0,
    }
}

/// The condensed Hessian and gradient of one real-time QP of a fresh solver
/// at the inputs `u` (no bound multipliers yet).
fn condensed_at(
    options: Options,
    x0: &[f64; NX],
    reference: &[[f64; NY]; N + 1],
    u: &[[f64; NU]; N],
) -> (Vec<[f64; NV]>, [f64; NV]) {
    let mut solver = Solver::boxed(params(), options);
    solver.set_initial_guess(u);
    let _ = solver.solve(x0, reference, &[[0.0; NSP]; N]);
    let qp = solver.condensed_qp();
    (qp.h.to_vec(), *qp.g)
}

#[test]
fn exact_condensed_hessian_is_the_cost_hessian() {
    {
        let p = params();
        let exact = Options {
            mode: Mode::RealTime,
            exact_hessian: true,
            exact_hessian_after: 0,
            projection: Projection::Never,
            ..default_options()
        };
        let gauss_newton = Options {
            exact_hessian: false,
            exact_hessian_after: usize::MAX,
            ..exact
        };
        // States [x, U, y, V, z, W, phi, P, theta, Q]: moving, tilted, off
        // the reference.
        // The point's size: larger residuals make the exact Hessian indefinite
        // here (the thrust-tilt coupling; 0.1 already does, as central
        // differences show), and `Projection::Never` then falls back to
        // Gauss-Newton.
        let sc = 0.01;
        let x0 = [
            0.0,
            0.4 * sc,
            0.0,
            -0.3 * sc,
            4.0 - 0.5 * sc,
            0.2 * sc,
            0.08 * sc,
            0.1 * sc,
            -0.06 * sc,
            -0.1 * sc,
        ];
        let reference = [[1.0 * sc, -0.8 * sc, 4.0 + 0.2 * sc]; N + 1];
        let hover = p.m * p.g;
        let mut u = [[hover, 0.0, 0.0]; N];
        for (k, uk) in u.iter_mut().enumerate() {
            let s = k as f64;
            uk[0] += 0.3 * sc * (0.7 * s).sin();
            uk[1] = 0.02 * sc * (0.3 * s).cos();
            uk[2] = -0.02 * sc * (0.5 * s).sin();
        }
        let (h, _) = condensed_at(exact, &x0, &reference, &u);
        let (h_gn, _) = condensed_at(gauss_newton, &x0, &reference, &u);
        let mut scale: f64 = 0.0;
        for row in &h {
            for v in row {
                scale = scale.max(v.abs());
            }
        }
        let (mut err, mut err_gn): (f64, f64) = (0.0, 0.0);
        for j in 0..NV {
            let (k, i) = (j / NU, j % NU);
            let step = 1e-5 * u[k][i].abs().max(1.0);
            let mut up = u;
            up[k][i] += step;
            let mut um = u;
            um[k][i] -= step;
            let (_, gp) = condensed_at(exact, &x0, &reference, &up);
            let (_, gm) = condensed_at(exact, &x0, &reference, &um);
            for a in 0..NV {
                let fd = (gp[a] - gm[a]) / (2.0 * step);
                err = err.max((h[a][j] - fd).abs());
                err_gn = err_gn.max((h_gn[a][j] - fd).abs());
            }
        }
        println!("max |H - FD| = {err:.2e}, Gauss-Newton {err_gn:.2e} (scale {scale:.2e})");
        assert!(err <= 1e-8 * scale, "exact: {err:e} (scale {scale:e})");
        assert!(
            err_gn >= 100.0 * err,
            "the point should need the exact terms: {err_gn:e} against {err:e}"
        );
    }
}

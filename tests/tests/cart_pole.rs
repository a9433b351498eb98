//! The macro serves users' own models: a cart-pole, not in the paper,
//! declared with `ocp!` and discretised with RK4. Its generated dynamics are
//! checked against a hand-written RK4 step and its Jacobians against central
//! finite differences.

#[path = "common/rng.rs"]
mod rng;
use rng::Rng;

dnmpc_codegen_macro::ocp! {
    /// A cart-pole: a cart of mass `mc` on a rail, a pole of mass `mp` and
    /// length `l` hinged on it; `theta = 0` is upright, the force `F` pushes
    /// the cart.
    name: CartPole,
    states: [s, theta, v, omega],
    inputs: [F],
    params: [mc, mp, l, g, ts, q_s, q_theta, r_F, F_max, s_max, c1, c2],
    dynamics: {
        d(s)/dt = v;
        d(theta)/dt = omega;
        d(v)/dt = (F + mp * sin(theta) * (l * powi(omega, 2) - g * cos(theta)))
            / (mc + mp * powi(sin(theta), 2));
        d(omega)/dt = (-F * cos(theta) - mp * l * powi(omega, 2) * cos(theta) * sin(theta)
            + (mc + mp) * g * sin(theta)) / (l * (mc + mp * powi(sin(theta), 2)));
    },
    discretization: rk4(ts),
    horizon: 30,
    outputs: [s, theta],
    cost: { q: [q_s, q_theta], r: [r_F], p: [q_s, q_theta] },
    bounds: {
        F: [-F_max, F_max],
        s: soft [-s_max, s_max] penalty(c1, c2),
    },
}

fn params() -> cart_pole::Params {
    cart_pole::Params {
        mc: 1.0,
        mp: 0.1,
        l: 0.5,
        g: 9.81,
        ts: 0.05,
        q_s: 1.0,
        q_theta: 10.0,
        r_F: 0.01,
        F_max: 10.0,
        s_max: 1.0,
        c1: 100.0,
        c2: 100.0,
    }
}

/// The cart-pole's equations of motion, written by hand.
fn f(x: [f64; 4], force: f64, p: &cart_pole::Params) -> [f64; 4] {
    let [_, th, v, om] = x;
    let (st, ct) = th.sin_cos();
    let den = p.mc + p.mp * st * st;
    let acc = (force + p.mp * st * (p.l * om * om - p.g * ct)) / den;
    let alpha =
        (-force * ct - p.mp * p.l * om * om * ct * st + (p.mc + p.mp) * p.g * st) / (p.l * den);
    [v, om, acc, alpha]
}

fn rk4(x: [f64; 4], force: f64, p: &cart_pole::Params) -> [f64; 4] {
    let h = p.ts;
    let add = |a: [f64; 4], b: [f64; 4], c: f64| [0, 1, 2, 3].map(|i| a[i] + c * b[i]);
    let k1 = f(x, force, p);
    let k2 = f(add(x, k1, h / 2.0), force, p);
    let k3 = f(add(x, k2, h / 2.0), force, p);
    let k4 = f(add(x, k3, h), force, p);
    [0, 1, 2, 3].map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// Seeded random test points.
fn points(n: usize) -> Vec<([f64; 4], f64)> {
    let mut rng = Rng::new(0x9e37_79b9_7f4a_7c15);
    let mut next = move || rng.next();
    (0..n)
        .map(|_| {
            (
                [next(), 3.0 * next(), 2.0 * next(), 4.0 * next()],
                10.0 * next(),
            )
        })
        .collect()
}

#[test]
fn sizes_and_names() {
    assert_eq!(cart_pole::NX, 4);
    assert_eq!(cart_pole::NU, 1);
    assert_eq!(cart_pole::NY, 2);
    assert_eq!(cart_pole::N, 30);
    assert_eq!(cart_pole::STATE_NAMES, ["s", "theta", "v", "omega"]);
    assert_eq!(cart_pole::BOUNDED_STATES, [0]);
    const { assert!(!cart_pole::A_CONSTANT) };
}

#[test]
fn generated_rk4_step_matches_the_hand_written_one() {
    let p = params();
    for (x, force) in points(200) {
        let got = cart_pole::discrete(&x, &[force], &[], &p);
        let want = rk4(x, force, &p);
        for i in 0..4 {
            let scale = want[i].abs().max(1.0);
            assert!(
                (got[i] - want[i]).abs() <= 1e-12 * scale,
                "x{i}: {} vs {}",
                got[i],
                want[i]
            );
        }
    }
}

#[test]
fn generated_jacobians_match_central_differences() {
    let p = params();
    for (x, force) in points(50) {
        let mut a = [[0.0; 4]; 4];
        let mut b = [[0.0; 1]; 4];
        let value = cart_pole::discrete_jacobians(&x, &[force], &[], &p, &mut a, &mut b);
        assert_eq!(value, cart_pole::discrete(&x, &[force], &[], &p));
        for j in 0..5 {
            let h = 1e-6;
            let (mut xp, mut xm, mut fp, mut fm) = (x, x, force, force);
            if j < 4 {
                xp[j] += h;
                xm[j] -= h;
            } else {
                fp += h;
                fm -= h;
            }
            let dp = cart_pole::discrete(&xp, &[fp], &[], &p);
            let dm = cart_pole::discrete(&xm, &[fm], &[], &p);
            for i in 0..4 {
                let fd = (dp[i] - dm[i]) / (2.0 * h);
                let exact = if j < 4 { a[i][j] } else { b[i][0] };
                assert!(
                    (fd - exact).abs() <= 1e-6 * exact.abs().max(1.0),
                    "d x{i} / d {j}: exact {exact}, differences {fd}"
                );
            }
        }
    }
}

#[test]
fn ocp_data_takes_the_declared_expressions() {
    let d = cart_pole::ocp_data(&params());
    assert_eq!(d.q, [1.0, 10.0]);
    assert_eq!(d.u_lb, [-10.0]);
    assert_eq!(d.u_ub, [10.0]);
    assert_eq!(d.x_lb, [-1.0]);
    assert_eq!(d.soft, [true]);
    // RK4: the cart position depends on the force from stage 1 on.
    assert_eq!(d.first_bounded_stage, 1);
}

#[test]
fn generated_solver_balances_the_pole() {
    // The whole generated solver serves the user's model: from 0.2 rad off
    // upright, closed loop on the model itself, the pole comes back up.
    let handle = std::thread::Builder::new()
        .spawn(|| {
            let p = params();
            let mut solver = cart_pole::CartPole::boxed(p, cart_pole::default_options());
            let reference = [[0.0; cart_pole::NY]; cart_pole::N + 1];
            let mut x = [0.0, 0.2, 0.0, 0.0];
            for _ in 0..60 {
                let report = solver.solve(&x, &reference, &[[]; cart_pole::N]);
                assert_eq!(report.status, cart_pole::Status::Converged, "{report:?}");
                assert!(report.stationarity <= 1e-8);
                let u = solver.inputs()[0];
                assert!(u[0].abs() <= 10.0 + 1e-9, "force within its bound");
                x = cart_pole::discrete(&x, &u, &[], &p);
            }
            x
        })
        .expect("thread");
    let x = handle.join().expect("no panic");
    assert!(x[1].abs() < 1e-2, "pole upright: theta = {}", x[1]);
    assert!(
        x[0].abs() < 1.0 + 1e-6,
        "cart within its soft bound: s = {}",
        x[0]
    );
}

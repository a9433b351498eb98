//! The plant: hover equilibrium, allocation round trip, RK4 order, options.

use approx::assert_abs_diff_eq;
use dnmpc_runtime::plant::{Allocation, Plant};
use dnmpc_runtime::settings::Settings;
use dnmpc_runtime::state::{at_rest, State, P, Q, R, THETA, U, W};
use proptest::prelude::*;

#[test]
fn hover_is_an_equilibrium_zero_acceleration_at_hover_thrust() {
    let s = Settings::default();
    let mut plant = Plant::new(&s);
    let d = plant.derived;
    let w = plant.rotor_speeds([d.hover_thrust, 0.0, 0.0, 0.0]);
    let x = at_rest([0.0, 0.0, 4.0], 0.0);
    let dx = plant.derivative(&x, &w);
    for v in dx {
        assert_abs_diff_eq!(v, 0.0, epsilon = 1e-12);
    }
    // and it stays there for a second of RK4
    let x1 = plant.advance(&x, &w, 1.0);
    for i in 0..12 {
        assert_abs_diff_eq!(x1[i], x[i], epsilon = 1e-9);
    }
    // a little more thrust accelerates up, z up
    let w = plant.rotor_speeds([d.hover_thrust + 0.65, 0.0, 0.0, 0.0]);
    assert!((plant.derivative(&x, &w)[W] - 1.0).abs() < 1e-9);
}

fn alloc() -> (Allocation, f64) {
    let d = Settings::default().derived();
    (
        Allocation::new(d.b, d.d, Settings::default().quadrotor.l),
        d.w_max,
    )
}

proptest! {
    #[test]
    fn allocation_round_trip_rotors(w in prop::array::uniform4(0.0f64..167.861)) {
        let (a, _) = alloc();
        let w2 = w.map(|v| v * v);
        let back = a.squared_speeds(a.wrench(w2));
        for i in 0..4 {
            prop_assert!((back[i] - w2[i]).abs() <= 1e-9 * (1.0 + w2[i]));
        }
    }

    #[test]
    fn allocation_round_trip_wrench(t in 0.0f64..12.0, mp in -0.7f64..0.7, mt in -0.7f64..0.7, my in -0.4f64..0.4) {
        let (a, _) = alloc();
        let u = [t, mp, mt, my];
        let back = a.wrench(a.squared_speeds(u));
        for i in 0..4 {
            prop_assert!((back[i] - u[i]).abs() <= 1e-9 * (1.0 + u[i].abs()));
        }
    }

    #[test]
    fn saturated_rotor_speeds_stay_in_range(t in -5.0f64..20.0, mp in -2.0f64..2.0, mt in -2.0f64..2.0, my in -1.0f64..1.0) {
        let mut plant = Plant::new(&Settings::default());
        let wmax = plant.derived.w_max;
        for w in plant.rotor_speeds([t, mp, mt, my]) {
            prop_assert!((0.0..=wmax).contains(&w));
        }
    }
}

#[test]
fn allocation_matches_equation_5() {
    let (a, _) = alloc();
    let d = Settings::default().derived();
    let l = Settings::default().quadrotor.l;
    let w2 = [1.0, 2.0, 3.0, 4.0];
    let u = a.wrench(w2);
    assert_abs_diff_eq!(u[0], d.b * 10.0, epsilon = 1e-15);
    assert_abs_diff_eq!(u[1], l * d.b * (4.0 - 2.0), epsilon = 1e-15);
    assert_abs_diff_eq!(u[2], l * d.b * (3.0 - 1.0), epsilon = 1e-15);
    assert_abs_diff_eq!(u[3], d.d * (-1.0 + 2.0 - 3.0 + 4.0), epsilon = 1e-15);
}

fn moving_state() -> State {
    let mut x = at_rest([0.5, -0.3, 2.0], 0.4);
    x[U] = 1.0;
    x[6] = 0.1;
    x[THETA] = -0.15;
    x[P] = 0.8;
    x[Q] = -0.6;
    x[R] = 0.5;
    x
}

#[test]
fn rk4_is_fourth_order() {
    let plant = Plant::new(&Settings::default());
    let w = [150.0, 110.0, 130.0, 125.0];
    let x0 = moving_state();
    let integrate = |h: f64| {
        let n = (1.0 / h).round() as usize;
        let mut x = x0;
        for _ in 0..n {
            x = plant.rk4_step(&x, &w, h);
        }
        x
    };
    let reference = integrate(1e-4);
    let err = |h: f64| {
        let x = integrate(h);
        (0..12)
            .map(|i| (x[i] - reference[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let (e1, e2, e3) = (err(0.1), err(0.05), err(0.025));
    let (o1, o2) = ((e1 / e2).log2(), (e2 / e3).log2());
    assert!((3.6..4.4).contains(&o1), "order {o1} ({e1:e} -> {e2:e})");
    assert!((3.6..4.4).contains(&o2), "order {o2} ({e2:e} -> {e3:e})");
}

#[test]
fn gyroscopic_sign_option() {
    let w = [150.0, 110.0, 130.0, 125.0];
    let x = moving_state();
    let std_plant = Plant::new(&Settings::default());
    let printed = Plant::new(
        &Settings::default()
            .with("plant.gyroscopic_sign", "printed")
            .unwrap(),
    );
    let (a, b) = (std_plant.derivative(&x, &w), printed.derivative(&x, &w));
    assert_eq!(a[P], b[P]);
    let s = Settings::default();
    let w_t = -w[0] + w[1] - w[2] + w[3];
    let expected = 2.0 * s.quadrotor.jr * w_t * x[P] / s.quadrotor.iyy;
    assert_abs_diff_eq!(a[Q] - b[Q], expected, epsilon = 1e-9);
}

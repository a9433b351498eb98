//! Offset-free tracking (`mpc.offset_free`): the disturbance estimate
//! converges to a constant disturbance at the rate `Ts / tau` per step, the
//! shifted input reference is the disturbed model's hover, and under a wrong
//! mass and a steady wind each MPC configuration's steady offset is removed;
//! the option is off by default and its time constant is validated.

use dnmpc_generated::{x_agent, z_agent};
use dnmpc_runtime::controllers::build;
use dnmpc_runtime::controllers::common::MpcSetup;
use dnmpc_runtime::controllers::offset_free::{thrust_shift, tilt_shift, DisturbanceEstimate};
use dnmpc_runtime::scenario::Scenario;
use dnmpc_runtime::settings::Settings;
use dnmpc_runtime::sim::{simulate, Run};

const MPCS: [&str; 4] = ["cnmpc-f", "cnmpc-r", "dnmpc", "mpc-pid"];

fn settings(sets: &[&str]) -> Settings {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Settings::load(None, &sets).expect("settings")
}

/// The Z agent's parameters at Table 1's mass and `Ts` = 0.05 s.
fn z_params() -> z_agent::Params {
    z_agent::Params {
        g: 9.806,
        m: 0.65,
        Az: 0.0,
        ts: 0.05,
        q_z: 10.0,
        p_z: 10.0,
        r_T: 0.09,
        T_ref: 0.0,
        T_min: 0.0,
        T_max: 20.0,
    }
}

/// Against a plant that is the Z model plus a constant `d_true`, the
/// estimate after `k` steps is `d_true (1 - (1 - Ts/tau)^k)`: the update
/// closes `Ts / tau` of the gap per step, whatever the input.
#[test]
fn the_estimate_converges_at_the_rate_of_its_time_constant() {
    let s = settings(&["mpc.offset_free=true", "mpc.disturbance_time_constant=0.25"]);
    let setup = MpcSetup::new(&s).expect("setup");
    let mut est = DisturbanceEstimate::<2, 1, 1, 1>::new(&setup, [1]);
    assert!(est.is_on());
    let p = z_params();
    let d_true = -1.5;
    let gain = 0.05 / 0.25;
    let mut x = [4.0, 0.0];
    for k in 0..40 {
        est.correct(&x, |x, u, s| z_agent::discrete(x, u, s, &p));
        let expect = d_true * (1.0 - (1.0f64 - gain).powi(k));
        assert!(
            (est.estimate()[0] - expect).abs() < 1e-12,
            "step {k}: {} against {expect}",
            est.estimate()[0]
        );
        let u = [6.0 + 0.1 * (k as f64).sin()];
        est.record(x, u, est.estimate());
        x = z_agent::discrete(&x, &u, &[d_true], &p);
    }
    est.reset();
    assert_eq!(est.estimate(), [0.0]);
}

/// Off (the default) the estimate stays 0 whatever the prediction error.
#[test]
fn off_by_default_the_estimate_stays_zero() {
    let s = Settings::default();
    assert!(!s.mpc.offset_free);
    let setup = MpcSetup::new(&s).expect("setup");
    assert_eq!(setup.offset_free, None);
    let mut est = DisturbanceEstimate::<2, 1, 1, 1>::new(&setup, [1]);
    let p = z_params();
    est.record([4.0, 0.0], [0.0], [0.0]);
    est.correct(&[4.0, -1.0], |x, u, s| z_agent::discrete(x, u, s, &p));
    assert!(!est.is_on());
    assert_eq!(est.estimate(), [0.0]);
}

/// The shifted inputs are the disturbed models' hover: with the thrust
/// `m g - m d_W` the Z model (16b) has no vertical acceleration, and with the
/// pitch of `tilt_shift` the X model (16d) at that thrust none along x.
#[test]
fn the_shifted_inputs_hold_the_disturbed_hover() {
    let p = z_params();
    let (d_u, d_w) = (0.8, -1.2);
    let t = p.m * p.g + thrust_shift(p.m, d_w);
    let f = z_agent::continuous(&[4.0, 0.0], &[t], &[d_w], &p);
    assert!(f[1].abs() < 1e-12, "{f:?}");
    let xp = x_agent::Params {
        m: p.m,
        Ax: 0.0,
        ts: 0.05,
        q_x: 35.0,
        p_x: 35.0,
        r_theta: 50.0,
        theta_max: 0.2618,
    };
    let theta = tilt_shift(p.m, p.g, d_w, d_u, 0.2618);
    let f = x_agent::continuous(&[0.0, 0.0], &[theta], &[t, d_u], &xp);
    assert!(f[1].abs() < 1e-12, "{f:?}");
    // beyond the tilt bound the shift saturates at it
    assert_eq!(tilt_shift(p.m, p.g, 0.0, -50.0, 0.2618), 0.2618);
}

/// Hover at (0, 0, 4) under the deviation cost (hover the nominal optimum,
/// `controllers.rs`) with the plant's mass +20 % and a steady wind (3, 2, 0)
/// m/s through 0.1 N s/m of unmodelled drag; 6 s, the error averaged over
/// the last 2 s (MPC-PID's attitude loop swings by +-0.25 rad in this wind,
/// with or without the option).
fn steady_error(name: &str, offset_free: bool) -> f64 {
    let of = format!("mpc.offset_free={offset_free}");
    let s = settings(&[
        "scenario.step.start=[0, 0, 4]",
        "scenario.step.target=[0, 0, 4]",
        "scenario.step.duration=6",
        "mpc.cost=deviation",
        "disturbances.mass_scale=1.2",
        "disturbances.mean_wind=[3, 2, 0]",
        "disturbances.unmodelled_drag=[0.1, 0.1, 0.1]",
        &of,
    ]);
    let sc = Scenario::from_name("step", &s).expect("scenario");
    let mut c = build(name, &s).expect("controller");
    let run: Run = simulate(&s, c.as_mut(), &sc);
    assert!(!run.metrics.health.diverged, "{name} {offset_free}");
    let tail: Vec<_> = run.trace.iter().filter(|r| r.t >= 4.0).collect();
    let mean = |i: usize| {
        tail.iter()
            .map(|r| r.state[i] - r.reference.position[i])
            .sum::<f64>()
            / tail.len() as f64
    };
    (0..3).map(|i| mean(i).powi(2)).sum::<f64>().sqrt()
}

/// Without the option each configuration settles 5 cm or more from the
/// hover point (the thrust short by the extra mass, the wind's drag
/// unopposed); with it within 1 cm.
#[test]
fn offset_free_removes_the_steady_offset_of_a_wrong_mass_and_a_steady_wind() {
    for name in MPCS {
        let off = steady_error(name, false);
        let on = steady_error(name, true);
        eprintln!("{name}: steady error {off:.4} m without, {on:.4} m with");
        assert!(off > 0.05, "{name}: {off} without offset-free tracking");
        assert!(on < 0.01, "{name}: {on} with offset-free tracking");
    }
}

/// The time constant outside `[mpc.ts, 100]` s is a one-line error naming
/// the field and the range.
#[test]
fn a_bad_time_constant_gets_a_one_line_error() {
    for v in ["0.01", "0", "-1", "1000", "nan"] {
        let set = format!("mpc.disturbance_time_constant={v}");
        let err = Settings::load(None, &[set]).expect_err(v).to_string();
        assert!(!err.contains('\n'), "{err}");
        assert!(
            err.contains("mpc.disturbance_time_constant") && err.contains("to 100 s"),
            "{v}: {err}"
        );
    }
}

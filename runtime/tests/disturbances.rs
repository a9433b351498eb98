//! The `[disturbances]` models against their definitions: the defaults fly
//! the pre-existing loop bit for bit without a random draw, the Dryden
//! filters' variance and autocorrelation, the sensor noise's statistics,
//! the motor lag's step response, the model error in the hover, the seed.

use dnmpc_runtime::controllers;
use dnmpc_runtime::disturbance::{Dryden, Rng, SensorNoise, Wind};
use dnmpc_runtime::plant::Plant;
use dnmpc_runtime::scenario::Scenario;
use dnmpc_runtime::settings::Settings;
use dnmpc_runtime::simulate;
use dnmpc_runtime::state::{at_rest, State, NX, P, U, W, Z};

/// The simulation loop as it was before `[disturbances]`: the true state
/// to the controller, the speeds held, `Plant::advance`.
fn pre_existing_loop(s: &Settings, name: &str, sc: &Scenario) -> Vec<(State, [f64; 4], [f64; 4])> {
    let mut c = controllers::build(name, s).unwrap();
    let mut plant = Plant::new(s);
    let period = c.period();
    let steps = (sc.duration / period - 1e-9).ceil() as usize;
    let mut state = sc.initial_state;
    c.reset(0.0, &state);
    let mut out = Vec::new();
    for k in 0..steps {
        let t = k as f64 * period;
        let o = c.step(t, &state, sc);
        let w = plant.rotor_speeds(o.wrench);
        out.push((state, o.wrench, w));
        state = plant.advance(&state, &w, period.min(sc.duration - t));
    }
    out
}

fn bits<const N: usize>(v: &[f64; N]) -> [u64; N] {
    v.map(f64::to_bits)
}

#[test]
fn defaults_fly_the_pre_existing_loop_bit_for_bit_and_draw_nothing() {
    let s = Settings::load(None, &["scenario.step.duration=3".into()]).unwrap();
    let sc = Scenario::from_name("step", &s).unwrap();
    for name in ["pid", "dnmpc"] {
        let old = pre_existing_loop(&s, name, &sc);
        let mut c = controllers::build(name, &s).unwrap();
        let run = simulate(&s, c.as_mut(), &sc);
        assert_eq!(run.trace.len(), old.len(), "{name}");
        for (row, (x, u, w)) in run.trace.iter().zip(&old) {
            assert_eq!(bits(&row.state), bits(x), "{name} state at t = {}", row.t);
            assert_eq!(bits(&row.wrench), bits(u), "{name} wrench at t = {}", row.t);
            assert_eq!(
                bits(&row.rotor_speeds),
                bits(w),
                "{name} speeds at t = {}",
                row.t
            );
        }
    }
    let mut noise = SensorNoise::new(&s);
    let x = at_rest([1.0, 2.0, 3.0], 0.5);
    assert_eq!(bits(&noise.measure(&x)), bits(&x));
    let mut wind = Wind::new(&s);
    assert!(wind.turbulence.is_none());
    assert_eq!(wind.next(0.001), [0.0; 3]);
    assert_eq!(noise.draws() + wind.draws(), 0);
}

/// Sample variance and autocorrelation at `lags` (steps) of `x`.
fn variance_and_correlation(x: &[f64], lags: &[usize]) -> (f64, Vec<f64>) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    let corr = lags
        .iter()
        .map(|&l| {
            let c: f64 = x[..x.len() - l]
                .iter()
                .zip(&x[l..])
                .map(|(a, b)| (a - mean) * (b - mean))
                .sum();
            c / (x.len() - l) as f64 / var
        })
        .collect();
    (var, corr)
}

/// Flies the Dryden filters `n` steps of `h` and checks the variance and
/// the autocorrelation near 0.5, 1 and 2 time constants against the forms.
fn check_dryden(h: f64, n: usize) {
    // V = 5 m/s, L = [10, 6, 4] m: T = L / V = [2, 1.2, 0.8] s
    let sigma = [1.5, 1.0, 0.7];
    let length = [10.0, 6.0, 4.0];
    let v = 5.0;
    let mut d = Dryden::new(sigma, length, v, Rng::new(42, 1));
    let mut series = [vec![], vec![], vec![]];
    for _ in 0..n {
        let g = d.gust();
        for i in 0..3 {
            series[i].push(g[i]);
        }
        d.step(h);
    }
    for i in 0..3 {
        let t = length[i] / v;
        let taus = [0.5 * t, t, 2.0 * t];
        let lags: Vec<usize> = taus.iter().map(|tau| (tau / h).round() as usize).collect();
        let (var, corr) = variance_and_correlation(&series[i], &lags);
        let rel = var / (sigma[i] * sigma[i]) - 1.0;
        eprintln!(
            "h {h}: component {i}: variance {var:.4} (sigma^2 {:.4})",
            sigma[i] * sigma[i]
        );
        assert!(rel.abs() < 0.03, "component {i}: variance {var}");
        for (&lag, r) in lags.iter().zip(&corr) {
            // the sampled lag nearest 0.5, 1 and 2 time constants
            let tau = lag as f64 * h;
            let x = v * tau / length[i];
            // R_u = exp(-V tau / L_u); R_v, R_w = (1 - V tau / (2 L)) exp(-V tau / L)
            let expected = if i == 0 {
                (-x).exp()
            } else {
                (1.0 - x / 2.0) * (-x).exp()
            };
            eprintln!("  tau {tau:.2} s: {r:.4} vs {expected:.4}");
            assert!(
                (r - expected).abs() < 0.015,
                "component {i}, tau {tau}: {r} vs {expected}"
            );
        }
    }
}

#[test]
fn dryden_variance_and_autocorrelation_match_mil_f_8785c() {
    // 30,000 s (>= 15,000 time constants) at a fine step
    check_dryden(0.02, 1_500_000);
}

#[test]
fn dryden_discretisation_is_exact_at_a_coarse_step() {
    // h = 0.4 s is half the shortest time constant: an exact discretisation
    // keeps the variance and the correlation
    check_dryden(0.4, 400_000);
}

#[test]
fn sensor_noise_has_its_mean_and_standard_deviation() {
    let s = Settings::load(
        None,
        &[
            "disturbances.noise_position=0.02".into(),
            "disturbances.noise_velocity=0.05".into(),
            "disturbances.noise_angle=0.01".into(),
            "disturbances.noise_rate=0.03".into(),
        ],
    )
    .unwrap();
    let mut noise = SensorNoise::new(&s);
    let x = at_rest([1.0, -2.0, 4.0], 0.3);
    let n = 200_000;
    let mut sum = [0.0; NX];
    let mut sq = [0.0; NX];
    let mut cross = 0.0; // x and y errors
    for _ in 0..n {
        let m = noise.measure(&x);
        for i in 0..NX {
            let e = m[i] - x[i];
            sum[i] += e;
            sq[i] += e * e;
        }
        cross += (m[0] - x[0]) * (m[1] - x[1]);
    }
    let nf = n as f64;
    for i in 0..NX {
        let sd = noise.std[i];
        let mean = sum[i] / nf;
        let std = (sq[i] / nf - mean * mean).sqrt();
        eprintln!("channel {i}: mean {mean:.2e}, std {std:.5} vs {sd}");
        assert!(
            mean.abs() < 4.0 * sd / nf.sqrt(),
            "channel {i}: mean {mean}"
        );
        assert!(
            (std / sd - 1.0).abs() < 0.01,
            "channel {i}: std {std} vs {sd}"
        );
    }
    let corr = cross / nf / (0.02 * 0.02);
    assert!(corr.abs() < 0.01, "x-y correlation {corr}");
}

#[test]
fn motor_lag_reaches_63_percent_at_one_time_constant() {
    let tau = 0.05;
    let s = Settings::load(None, &[format!("disturbances.motor_time_constant={tau}")]).unwrap();
    let mut plant = Plant::new(&s);
    let w0 = plant.derived.hover_rotor_speed;
    assert_eq!(plant.rotors, [w0; 4]);
    let cmd = [1.2 * w0; 4];
    let mut x = at_rest([0.0, 0.0, 4.0], 0.0);
    let steps = (tau / plant.dt).round() as usize;
    for _ in 0..steps {
        x = plant.step(&x, &cmd, plant.dt);
    }
    let fraction = (plant.rotors[0] - w0) / (cmd[0] - w0);
    assert!(
        (fraction - (1.0 - (-1f64).exp())).abs() < 1e-9,
        "{fraction}"
    );
    assert!((fraction - 0.632).abs() < 1e-3);
    for _ in 0..2 * steps {
        x = plant.step(&x, &cmd, plant.dt);
    }
    let fraction = (plant.rotors[0] - w0) / (cmd[0] - w0);
    assert!((fraction - 0.9502).abs() < 1e-4, "{fraction}");
    // the lagged thrust climbs slower than the instant one
    let instant = Plant::new(&Settings::default());
    let x0 = at_rest([0.0, 0.0, 4.0], 0.0);
    let z_instant = instant.advance(&x0, &cmd, 3.0 * tau)[Z];
    assert!(x[Z] < z_instant && x[Z] > x0[Z]);
    // no lag: the rotors take the command at once
    let mut plain = Plant::new(&Settings::default());
    plain.step(&x0, &cmd, plain.dt);
    assert_eq!(plain.rotors, cmd);
}

#[test]
fn model_error_shows_in_the_hover() {
    let nominal = Settings::default();
    let hover = [nominal.derived().hover_rotor_speed; 4];
    let x0 = at_rest([0.0, 0.0, 4.0], 0.0);
    let heavy = Settings::load(None, &["disturbances.mass_scale=1.2".into()]).unwrap();
    let plant = Plant::new(&heavy);
    assert!((plant.m - 1.2 * nominal.quadrotor.m).abs() < 1e-15);
    let g = nominal.quadrotor.g;
    let sink = -g * (1.0 - 1.0 / 1.2);
    assert!((plant.derivative(&x0, &hover)[W] - sink).abs() < 1e-12);
    let z = plant.advance(&x0, &hover, 1.0)[Z];
    assert!((z - (4.0 + 0.5 * sink)).abs() < 1e-9, "{z}");
    // the nominal plant holds the hover
    let z = Plant::new(&nominal).advance(&x0, &hover, 1.0)[Z];
    assert!((z - 4.0).abs() < 1e-9);
    // twice the roll inertia, half the roll acceleration
    let inert = Settings::load(None, &["disturbances.inertia_scale=[2, 1, 1]".into()]).unwrap();
    let mphi = [nominal.derived().hover_thrust, 0.01, 0.0, 0.0];
    let mut p0 = Plant::new(&nominal);
    let mut p1 = Plant::new(&inert);
    let (w0, w1) = (p0.rotor_speeds(mphi), p1.rotor_speeds(mphi));
    let ratio = p1.derivative(&x0, &w1)[P] / p0.derivative(&x0, &w0)[P];
    assert!((ratio - 0.5).abs() < 1e-12);
    // a 5 m/s wind on 0.2 N s/m of unmodelled drag pushes at rest with 1 N
    let windy = Settings::load(
        None,
        &[
            "disturbances.unmodelled_drag=[0.2, 0.2, 0.2]".into(),
            "disturbances.mean_wind=[5, 0, 0]".into(),
        ],
    )
    .unwrap();
    let mut plant = Plant::new(&windy);
    let mut wind = Wind::new(&windy);
    plant.wind = wind.next(plant.dt);
    let a = plant.derivative(&x0, &hover)[U];
    assert!((a - 0.2 * 5.0 / nominal.quadrotor.m).abs() < 1e-9, "{a}");
}

fn everything_on(seed: u64) -> Settings {
    Settings::load(
        None,
        &[
            "scenario.step.duration=4".into(),
            format!("disturbances.seed={seed}"),
            "disturbances.noise_position=0.005".into(),
            "disturbances.noise_velocity=0.02".into(),
            "disturbances.noise_angle=0.002".into(),
            "disturbances.noise_rate=0.01".into(),
            "disturbances.mass_scale=1.1".into(),
            "disturbances.inertia_scale=[1.2, 0.8, 1.1]".into(),
            "disturbances.unmodelled_drag=[0.1, 0.1, 0.1]".into(),
            "disturbances.motor_time_constant=0.03".into(),
            "disturbances.mean_wind=[2, 1, 0]".into(),
            "disturbances.turbulence_intensity=[1, 1, 0.5]".into(),
            "disturbances.computation_delay=true".into(),
        ],
    )
    .unwrap()
}

#[test]
fn same_seed_same_trace_other_seed_other_trace() {
    let fly = |seed: u64| {
        let s = everything_on(seed);
        let sc = Scenario::from_name("step", &s).unwrap();
        let mut c = controllers::build("pid", &s).unwrap();
        simulate(&s, c.as_mut(), &sc)
    };
    let (a, b, c) = (fly(7), fly(7), fly(8));
    assert!(!a.metrics.health.diverged);
    assert_eq!(a.trace.len(), b.trace.len());
    for (ra, rb) in a.trace.iter().zip(&b.trace) {
        assert_eq!(bits(&ra.state), bits(&rb.state));
        assert_eq!(bits(&ra.rotor_speeds), bits(&rb.rotor_speeds));
    }
    assert!(a
        .trace
        .iter()
        .zip(&c.trace)
        .any(|(ra, rc)| ra.state != rc.state));
}

#[test]
fn computation_delay_applies_the_last_output() {
    let s = Settings::load(
        None,
        &[
            "scenario.step.duration=1".into(),
            "disturbances.computation_delay=true".into(),
        ],
    )
    .unwrap();
    let sc = Scenario::from_name("step", &s).unwrap();
    let mut c = controllers::build("pid", &s).unwrap();
    let run = simulate(&s, c.as_mut(), &sc);
    let mut alloc = Plant::new(&s);
    let hover = alloc.rotor_speeds([s.derived().hover_thrust, 0.0, 0.0, 0.0]);
    assert_eq!(run.trace[0].rotor_speeds, hover);
    for k in 1..run.trace.len() {
        let w = alloc.rotor_speeds(run.trace[k - 1].wrench);
        assert_eq!(run.trace[k].rotor_speeds, w, "step {k}");
    }
}

#[test]
fn out_of_range_values_are_one_line_errors_naming_the_field() {
    for (set, key) in [
        ("disturbances.noise_angle=-0.1", "disturbances.noise_angle"),
        ("disturbances.mass_scale=0", "disturbances.mass_scale"),
        (
            "disturbances.inertia_scale=[1, -1, 1]",
            "disturbances.inertia_scale[1]",
        ),
        (
            "disturbances.drag_scale=[1, 1, 0]",
            "disturbances.drag_scale[2]",
        ),
        (
            "disturbances.unmodelled_drag=[-1, 0, 0]",
            "disturbances.unmodelled_drag[0]",
        ),
        (
            "disturbances.motor_time_constant=-0.01",
            "disturbances.motor_time_constant",
        ),
        (
            "disturbances.mean_wind=[0, 80, 0]",
            "disturbances.mean_wind[1]",
        ),
        (
            "disturbances.turbulence_intensity=[0, 0, -1]",
            "disturbances.turbulence_intensity[2]",
        ),
        (
            "disturbances.turbulence_length_scale=[0, 1, 1]",
            "disturbances.turbulence_length_scale[0]",
        ),
        (
            "disturbances.turbulence_airspeed=nan",
            "disturbances.turbulence_airspeed",
        ),
    ] {
        let e = Settings::load(None, &[set.into()]).unwrap_err().to_string();
        assert!(e.contains(key) && e.contains("allowed"), "{set}: {e}");
        assert!(!e.contains('\n'), "{e}");
    }
}

#[test]
fn wind_is_the_mean_plus_gusts_along_the_mean_winds_axes() {
    let s = Settings::load(
        None,
        &[
            "disturbances.seed=3".into(),
            "disturbances.mean_wind=[3, 4, 0]".into(),
            "disturbances.turbulence_intensity=[1, 0.5, 0.25]".into(),
        ],
    )
    .unwrap();
    let mut wind = Wind::new(&s);
    // longitudinal along (3, 4) / 5, lateral to its left, vertical up
    assert_eq!(
        wind.axes,
        [[0.6, 0.8, 0.0], [-0.8, 0.6, 0.0], [0.0, 0.0, 1.0]]
    );
    let h = 0.05;
    let n = 400_000; // 20,000 s; T_u = 29.76 m / 5 m/s = 6 s
    let (mut sum, mut sq) = ([0.0; 3], [0.0; 3]);
    for _ in 0..n {
        let v = wind.next(h);
        let d = [v[0] - 3.0, v[1] - 4.0, v[2]];
        // back into the gust axes
        for (k, axis) in wind.axes.iter().enumerate() {
            let g: f64 = axis.iter().zip(&d).map(|(a, b)| a * b).sum();
            sum[k] += g;
            sq[k] += g * g;
        }
    }
    let nf = n as f64;
    for (k, sigma) in [1.0, 0.5, 0.25].into_iter().enumerate() {
        let mean = sum[k] / nf;
        let std = (sq[k] / nf - mean * mean).sqrt();
        eprintln!("gust axis {k}: mean {mean:.4}, std {std:.4} vs {sigma}");
        assert!(mean.abs() < 0.1 * sigma, "axis {k}: mean {mean}");
        assert!((std / sigma - 1.0).abs() < 0.1, "axis {k}: std {std}");
    }
}

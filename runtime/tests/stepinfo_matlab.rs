//! `stepinfo` against MATLAB's documented values for two transfer functions.
//!
//! MATLAB's `stepinfo(sys)` takes the step response on `step`'s automatic,
//! uniform time grid and applies the sampled-data definitions to it: the
//! documented PeakTime (8.0530 s, 0.5987 s) is a grid point, not the
//! continuous peak (8.0839 s, 0.6079 s), and the Peak is the sample there.
//! So the responses are sampled on a uniform grid through that PeakTime,
//! `dt = PeakTime / k` (k = 92 and 32: the grids on which all nine
//! documented values agree; nearby k move RiseTime, SettlingTime and
//! SettlingMin in the fourth digit), each sample exact to ~1e-10 (RK4 on
//! the controllable canonical form with 100 substeps per sample).

use dnmpc_runtime::metrics::stepinfo;

/// Step response of `num(s)/den(s)` (descending powers, `den` monic after
/// normalisation, strictly proper or proper) sampled every `dt` up to `tf`.
fn step_response(num: &[f64], den: &[f64], dt: f64, tf: f64) -> (Vec<f64>, Vec<f64>) {
    let a0 = den[0];
    let den: Vec<f64> = den.iter().map(|v| v / a0).collect();
    let n = den.len() - 1;
    let mut b = vec![0.0; n + 1];
    let off = n + 1 - num.len();
    for (i, v) in num.iter().enumerate() {
        b[off + i] = v / a0;
    }
    // y = c x + d u with x' = A x + B u (controllable canonical form)
    let d = b[0];
    let c: Vec<f64> = (0..n).map(|i| b[n - i] - d * den[n - i]).collect();
    let f = |x: &[f64]| -> Vec<f64> {
        let mut dx = vec![0.0; n];
        dx[..(n - 1)].copy_from_slice(&x[1..n]);
        dx[n - 1] = 1.0 - (0..n).map(|i| den[n - i] * x[i]).sum::<f64>();
        dx
    };
    let steps = (tf / dt).round() as usize;
    let mut x = vec![0.0; n];
    let mut t = Vec::with_capacity(steps + 1);
    let mut y = Vec::with_capacity(steps + 1);
    for k in 0..=steps {
        t.push(k as f64 * dt);
        y.push(c.iter().zip(&x).map(|(ci, xi)| ci * xi).sum::<f64>() + d);
        let k1 = f(&x);
        let x2: Vec<f64> = x.iter().zip(&k1).map(|(a, k)| a + dt / 2.0 * k).collect();
        let k2 = f(&x2);
        let x3: Vec<f64> = x.iter().zip(&k2).map(|(a, k)| a + dt / 2.0 * k).collect();
        let k3 = f(&x3);
        let x4: Vec<f64> = x.iter().zip(&k3).map(|(a, k)| a + dt * k).collect();
        let k4 = f(&x4);
        for i in 0..n {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    (t, y)
}

fn step_response_grid(num: &[f64], den: &[f64], dt: f64, tf: f64) -> (Vec<f64>, Vec<f64>) {
    let sub = 100;
    let (t, y) = step_response(num, den, dt / sub as f64, tf);
    let t: Vec<f64> = t.iter().step_by(sub).cloned().collect();
    let y: Vec<f64> = y.iter().step_by(sub).cloned().collect();
    (t, y)
}

fn agree(name: &str, got: f64, want: f64) {
    // the four decimals MATLAB prints (half a unit, plus slack for its grid
    // being known only through a rounded PeakTime)
    assert!(
        (got - want).abs() <= 0.6e-4 * want.abs().max(1.0),
        "{name}: got {got:.6}, MATLAB {want}"
    );
}

#[test]
fn matlab_doc_example_tf_1_5_5_over_1_165_5_65_2() {
    let num = [1.0, 5.0, 5.0];
    let den = [1.0, 1.65, 5.0, 6.5, 2.0];
    let (t, y) = step_response_grid(&num, &den, 8.0530 / 92.0, 60.0);
    let yfinal = 5.0 / 2.0; // DC gain, as stepinfo(sys) uses
    let s = stepinfo(&t, &y, yfinal, 0.0, 0.02);
    agree("RiseTime", s.rise_time, 3.8456);
    agree("TransientTime", s.transient_time, 27.9762);
    agree("SettlingTime", s.settling_time, 27.9762);
    agree("SettlingMin", s.settling_min, 2.0689);
    agree("SettlingMax", s.settling_max, 2.6873);
    agree("Overshoot", s.overshoot, 7.4915);
    agree("Undershoot", s.undershoot, 0.0);
    agree("Peak", s.peak, 2.6873);
    agree("PeakTime", s.peak_time, 8.0530);
}

#[test]
fn matlab_doc_example_tf_8_18_32_over_1_6_14_24() {
    let num = [8.0, 18.0, 32.0];
    let den = [1.0, 6.0, 14.0, 24.0];
    let (t, y) = step_response_grid(&num, &den, 0.5987 / 32.0, 10.0);
    let yfinal = 32.0 / 24.0;
    let s = stepinfo(&t, &y, yfinal, 0.0, 0.02);
    agree("RiseTime", s.rise_time, 0.2087);
    agree("TransientTime", s.transient_time, 3.4972);
    agree("SettlingTime", s.settling_time, 3.4972);
    agree("SettlingMin", s.settling_min, 1.1956);
    agree("SettlingMax", s.settling_max, 1.6871);
    agree("Overshoot", s.overshoot, 26.5302);
    agree("Undershoot", s.undershoot, 0.0);
    agree("Peak", s.peak, 1.6871);
    agree("PeakTime", s.peak_time, 0.5987);
    // MATLAB: a 0.5 % threshold settles at 4.8896
    let s = stepinfo(&t, &y, yfinal, 0.0, 0.005);
    agree("SettlingTime 0.5%", s.settling_time, 4.8896);
}

#[test]
fn fine_grid_tends_to_the_continuous_values() {
    // on a fine grid the sampled definitions converge to the continuous
    // ones: the peak moves to the true maximum, the crossings barely move
    let num = [8.0, 18.0, 32.0];
    let den = [1.0, 6.0, 14.0, 24.0];
    let (t, y) = step_response(&num, &den, 1e-4, 10.0);
    let s = stepinfo(&t, &y, 32.0 / 24.0, 0.0, 0.02);
    assert!((s.peak_time - 0.6079).abs() < 2e-4, "{}", s.peak_time);
    assert!((s.rise_time - 0.2087).abs() < 1e-4);
    assert!((s.settling_time - 3.4972).abs() < 1e-4);
}

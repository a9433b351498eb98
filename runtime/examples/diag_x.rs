//! temporary diagnostic: X agent closed loop
use dnmpc_generated::x_agent as f;
use std::time::Instant;
fn main() {
    let vals = [0.65, 10e-15, 0.05, 35.0, 35.0, 50.0, 0.2618];
    let p = f::Params::from_slice(&vals).unwrap();
    let mut o = f::Options::default();
    if let Ok(v) = std::env::var("HR") {
        o.hessian_reuse_step = v.parse().unwrap();
    }
    let mut s = f::Solver::new(p, o);
    let mut x;
    let stage = [[0.65 * 9.806; f::NSP]; f::N];
    let mut r = [[0.0; f::NY]; f::N + 1];
    let reps: usize = std::env::args()
        .nth(1)
        .map(|v| v.parse().unwrap())
        .unwrap_or(5);
    let mut times = vec![];
    let (mut sqp, mut qpi, mut fails) = (0, 0, 0);
    for _ in 0..reps {
        s.reset();
        x = [0.0; f::NX];
        for step in 0..800 {
            let t = step as f64 * 0.05;
            for k in 0..=f::N {
                r[k] = [4.0 * (2.0 * std::f64::consts::PI * (t + k as f64 * 0.05) / 20.0).sin()];
            }
            let c = Instant::now();
            let rep = s.solve(&x, &r, &stage);
            times.push(c.elapsed().as_secs_f64() * 1e6);
            sqp += rep.sqp_iterations;
            qpi += rep.qp_iterations;
            if rep.status != f::Status::Converged {
                fails += 1;
            }
            let u0 = s.inputs()[0];
            x = f::discrete(&x, &u0, &stage[0], &p);
        }
    }
    let n = times.len();
    times.sort_by(f64::total_cmp);
    println!(
        "X: median {:.2} us p99 {:.2}, sqp/solve {:.2} qp/solve {:.2} fails {fails}",
        times[n / 2],
        times[n * 99 / 100],
        sqp as f64 / n as f64,
        qpi as f64 / n as f64
    );
}

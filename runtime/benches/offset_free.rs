//! `cargo bench -p dnmpc-runtime --bench offset_free`: one DNMPC control
//! step (the five agents' solves and offset-free tracking's update), with
//! `mpc.offset_free` on and off, along the infinity flown with a mass x 1.2
//! (so the disturbance estimate, and with it each step's input reference,
//! moves). The flight is flown once; the bench replays its states through a
//! fresh controller, which flies the same steps (the controller is
//! deterministic), timing `Controller::step` only. `dnmpc.threads = false`:
//! the agents in sequence, free of thread hand-offs on a shared machine.

use std::time::{Duration, Instant};

use criterion::{black_box, Criterion};
use dnmpc_runtime::controllers;
use dnmpc_runtime::scenario::Scenario;
use dnmpc_runtime::settings::Settings;
use dnmpc_runtime::sim::simulate;

fn settings(offset_free: bool) -> Settings {
    let sets = [
        format!("mpc.offset_free={offset_free}"),
        "disturbances.mass_scale=1.2".to_string(),
        "dnmpc.threads=false".to_string(),
    ];
    Settings::load(None, &sets).expect("valid settings")
}

/// Times `iters` consecutive steps of `config` replaying the flight.
fn bench_row(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    config: &str,
    offset_free: bool,
) {
    let s = settings(offset_free);
    let scenario = Scenario::from_name("infinity", &s).expect("scenario");
    let mut ctrl = controllers::build(config, &s).expect("controller");
    let run = simulate(&s, ctrl.as_mut(), &scenario);
    let states: Vec<_> = run.trace.iter().map(|r| (r.t, r.state)).collect();
    let mut k = states.len();
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                if k == states.len() {
                    ctrl.reset(0.0, &states[0].1);
                    k = 0;
                }
                let (t, x) = &states[k];
                let clock = Instant::now();
                let out = ctrl.step(*t, black_box(x), &scenario);
                total += clock.elapsed();
                black_box(out);
                k += 1;
            }
            total
        })
    });
}

fn main() {
    let mut c = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4))
        .configure_from_args();
    let mut group = c.benchmark_group("controller step");
    bench_row(&mut group, "DNMPC offset-free on", "dnmpc", true);
    bench_row(&mut group, "DNMPC offset-free off", "dnmpc", false);
    bench_row(&mut group, "CNMPC-R offset-free on", "cnmpc-r", true);
    group.finish();
    c.final_summary();
}

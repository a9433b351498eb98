//! Nothing allocates after set-up: a counting global allocator sees zero
//! allocations during 100 closed-loop solves of every hand-written model.
#![allow(clippy::needless_range_loop, clippy::reversed_empty_ranges)]
mod common;

use common::{nl2, roll_agent, x_agent, z_agent, Ocp};
use dnmpc_solver::{Mode, Options, Status};
use std::alloc::{GlobalAlloc, Layout, System};
use std::marker::PhantomData;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Count only the allocations of the thread that runs the solvers (the test
    /// harness's own threads may allocate at any time).
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn count() {
    if COUNTING.with(|c| c.get()) {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations counted during 100 closed-loop solves of `S` in `mode` on
/// its own model (the solver built before counting), and the converged ones.
fn count_closed_loop<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    _solver: PhantomData<S>,
    mode: Mode,
    refn: impl Fn(usize) -> [f64; NY],
    stagefn: impl Fn(usize) -> [f64; NSP],
) -> (usize, usize)
where
    S::Params: Default,
{
    let options = Options {
        mode,
        ..S::default_options()
    };
    let params = S::Params::default();
    let mut solver = S::boxed_with_data(params, S::ocp_data(&params), options);
    let mut x = [0.0; NX];
    let mut reference = [[0.0; NY]; N1];
    let mut stage = [[0.0; NSP]; N];
    let mut converged = 0usize;
    COUNTING.with(|c| c.set(true));
    let before = ALLOCS.load(Ordering::SeqCst);
    for t in 0..100usize {
        for k in 0..=N {
            reference[k] = refn(t + k);
        }
        for k in 0..N {
            stage[k] = stagefn(t + k);
        }
        let rep = solver.solve(&x, &reference, &stage);
        converged += usize::from(rep.status == Status::Converged);
        x = S::discrete(&x, &solver.inputs()[0], &stage[0], &params);
    }
    let after = ALLOCS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(false));
    (after - before, converged)
}

#[test]
fn no_allocation_in_closed_loop() {
    // A thread of its own, spawned before counting: the counter sees only its allocations.
    std::thread::Builder::new()
        .spawn(|| {
            // The counter sees this thread's allocations.
            COUNTING.with(|c| c.set(true));
            let probe = ALLOCS.load(Ordering::SeqCst);
            drop(std::hint::black_box(vec![1u8; 16]));
            assert!(
                ALLOCS.load(Ordering::SeqCst) > probe,
                "counting allocator inactive"
            );
            COUNTING.with(|c| c.set(false));
            let mut results = [(0usize, 0usize); 8];
            for (i, mode) in [z_agent::Mode::Converged, z_agent::Mode::RealTime]
                .into_iter()
                .enumerate()
            {
                let xm = if i == 0 {
                    x_agent::Mode::Converged
                } else {
                    x_agent::Mode::RealTime
                };
                let rm = if i == 0 {
                    roll_agent::Mode::Converged
                } else {
                    roll_agent::Mode::RealTime
                };
                let nm = if i == 0 {
                    nl2::Mode::Converged
                } else {
                    nl2::Mode::RealTime
                };
                results[4 * i] = count_closed_loop(
                    PhantomData::<z_agent::Solver>,
                    mode,
                    |t: usize| [if t < 50 { 4.0 } else { 2.0 }],
                    |_t| [],
                );
                results[4 * i + 1] = count_closed_loop(
                    PhantomData::<x_agent::Solver>,
                    xm,
                    |t: usize| [(t as f64 * 0.05).sin() * 3.0],
                    |_t| [6.3739],
                );
                results[4 * i + 2] = count_closed_loop(
                    PhantomData::<roll_agent::Solver>,
                    rm,
                    |t: usize| [if t % 60 < 30 { 0.5 } else { -0.5 }],
                    |_t| [],
                );
                results[4 * i + 3] = count_closed_loop(
                    PhantomData::<nl2::Solver>,
                    nm,
                    |t: usize| [if t % 60 < 30 { 1.5 } else { -1.0 }],
                    |_t| [],
                );
            }
            for (i, (allocs, conv)) in results.iter().enumerate() {
                println!("run {i}: {allocs} allocations, {conv}/100 converged");
                assert_eq!(*allocs, 0, "run {i} allocated");
                if i < 4 {
                    assert_eq!(*conv, 100, "run {i}");
                }
            }
        })
        .expect("spawn")
        .join()
        .expect("test thread panicked");
}

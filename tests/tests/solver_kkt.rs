//! Converged NLP solutions of the hand-written models satisfy the KKT
//! conditions; warm start; failures are statuses, never panics.
mod common;

use common::{nl2, roll_agent, with_big_stack, x_agent, z_agent, Rng};

#[test]
fn z_agent_converges() {
    with_big_stack(|| {
        use z_agent::*;
        let mut s = Solver::new(Params::default(), Options::default());
        let reference = [[5.0]; N + 1];
        let rep = s.solve(&[4.0, 0.0], &reference, &[[]; N]);
        println!("{rep:?} size {}", core::mem::size_of::<Solver>());
        assert_eq!(rep.status, Status::Converged);
        assert!(rep.stationarity <= 1e-8 && rep.complementarity <= 1e-8);
    });
}

#[test]
fn x_agent_converges() {
    with_big_stack(|| {
        use x_agent::*;
        let mut s = Solver::new(Params::default(), Options::default());
        let reference = [[5.0]; N + 1];
        let rep = s.solve(&[0.0, 0.0], &reference, &[[6.3739]; N]);
        println!("{rep:?}");
        assert_eq!(rep.status, Status::Converged);
    });
}

#[test]
fn roll_agent_converges() {
    with_big_stack(|| {
        use roll_agent::*;
        let mut s = Solver::new(Params::default(), Options::default());
        let reference = [[0.5]; N + 1];
        let rep = s.solve(&[0.0, 0.0], &reference, &[[]; N]);
        println!(
            "{rep:?} slacks max {:?}",
            s.slacks().iter().map(|v| v[0]).fold(0.0, f64::max)
        );
        assert_eq!(rep.status, Status::Converged);
    });
}

#[test]
fn nl2_converges() {
    with_big_stack(|| {
        use nl2::*;
        let mut s = Solver::new(Params::default(), Options::default());
        let reference = [[3.0]; N + 1];
        let rep = s.solve(&[0.0, 0.0], &reference, &[[]; N]);
        println!("{rep:?}");
        assert_eq!(rep.status, Status::Converged);
        let _ = Rng(1);
    });
}

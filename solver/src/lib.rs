//! The solver library of dnmpc: a condensed single-shooting SQP with a
//! dual active-set QP, written once for every problem.
//!
//! A module that dnmpc generates from a declaration holds only what depends
//! on it (sizes, the dynamics and their derivatives, the cost data) and
//! binds it here by implementing [`Model`] for its `Problem` type; its
//! solver is [`Solver`] instantiated with the problem's sizes by
//! [`solver_type!`]. The algorithm is described in `docs/solver.md`.
//!
//! `core` only: no heap (unless the `alloc` feature is on, which adds
//! constructors that allocate the solver once), no dependencies.
#![no_std]
#![warn(missing_docs)]
// Sizes are const parameters: for some problems a loop over `0..NSB` is
// empty, an index is taken modulo 1 or a product is by 0 or 1.
#![allow(
    clippy::needless_range_loop,
    clippy::reversed_empty_ranges,
    clippy::absurd_extreme_comparisons,
    clippy::modulo_one,
    clippy::unnecessary_min_or_max,
    clippy::identity_op,
    clippy::erasing_op,
    clippy::too_many_arguments,
    clippy::type_complexity
)]

#[cfg(feature = "alloc")]
extern crate alloc;

/// An `impl` block of [`Solver`] over all its generic parameters (with a
/// leading `trait Path;`, an impl of that trait).
macro_rules! impl_solver {
    (trait $tr:path; $($body:tt)*) => {
        impl_solver!(@impl [$tr for] $($body)*);
    };
    (@impl [$($tr:tt)*] $($body:tt)*) => {
        impl<
            M: $crate::model::Model<NX, NU, NY, NSP, NSB, NIC, NZ, NYE>,
            const NX: usize,
            const NU: usize,
            const NY: usize,
            const NSP: usize,
            const NSB: usize,
            const NIC: usize,
            const N: usize,
            const N1: usize,
            const NZ: usize,
            const NV: usize,
            const NRB: usize,
            const NRI: usize,
            const NR: usize,
            const NCON: usize,
            const NACT: usize,
            const NLDL: usize,
            const HINV_N: usize,
            const NAM: usize,
            const NAP: usize,
            const NYS: usize,
            const NCS: usize,
            const NWS: usize,
            const NYE: usize,
            const NYT: usize,
        > $($tr)*
            $crate::solver::Solver<
                M, NX, NU, NY, NSP, NSB, NIC, N, N1, NZ, NV, NRB, NRI, NR, NCON, NACT, NLDL,
                HINV_N, NAM, NAP, NYS, NCS, NWS, NYE, NYT,
            >
        {
            $($body)*
        }
    };
    ($($body:tt)*) => {
        impl_solver!(@impl [] $($body)*);
    };
}

mod anderson;
mod augmentation;
mod cold;
mod condensed;
mod condensing;
mod face;
mod globalisation;
mod lifted;
mod linalg;
pub mod math;
mod memory;
mod model;
mod ocp;
mod options;
mod psd;
mod qp;
mod regularisation;
pub mod riccati;
mod solver;
mod sqp;
mod state;
pub mod tol;

pub use augmentation::{AugmentedFactors, FactorSolve};
pub use condensed::CondensedQp;
pub use memory::{solver_bytes, MemorySizes};
pub use model::{InputConstraints, Model, OcpData};
pub use ocp::{FlatQp, Ocp};
pub use options::{Mode, Options, Projection, SolveReport, Status, MERIT_MEMORY_MAX};
pub use riccati::{
    KktResiduals, StageQp, StageQpOptions, StageQpReport, StageQpSolver, StageQpStatus,
};
pub use solver::Solver;

/// `Solver::qp_face`'s primal hot start is tried when FACE_COST_RATIO of its
/// steps (the dense reduced factor, |F|^3 / 6 multiply-adds for the free
/// inputs F, and the rows' Schur complement) cost at most the transformed
/// normals, Gram entries and factor of the working set that the dual
/// iterations' hot start computes, and continued while its steps together
/// cost at most FACE_COST_RATIO times that.
const FACE_COST_RATIO: usize = 2;
/// Primal-dual active-set steps of `Solver::qp_face` before it gives up.
const FACE_STEPS: usize = 6;
/// Smallest quadratic slack penalty c2 used by the QP (its Hessian must be positive).
pub const SLACK_C2_MIN: f64 = 1e-8;
/// Largest depth of the Anderson acceleration (`Options::anderson_depth`).
pub const AA_MAX: usize = 4;

/// The [`Solver`] type of a problem: `model` implements [`Model`] with the
/// sizes given; the derived sizes (horizon + 1, QP variables and rows, the
/// working set, the tables of the linear and constant-A paths) are computed
/// here, once for every generated module, and checked by the solver at
/// compile time.
/// A model whose outputs are expressions (not `Model::STATE_OUTPUTS`) adds
/// `state_outputs = false` after `b_constant`, one with path constraints
/// (not `Model::PLAIN_BOUNDS`) `plain_bounds = false`; one whose terminal
/// outputs are not `ny` many gives their count `nye = ..` after `ny` (with
/// `state_outputs = false`).
#[macro_export]
macro_rules! solver_type {
    ($model:ty; nx = $nx:expr, nu = $nu:expr, ny = $ny:expr, nsp = $nsp:expr,
     nsb = $nsb:expr, nic = $nic:expr, n = $n:expr,
     a_constant = $a:expr, b_constant = $b:expr, state_outputs = $so:expr,
     plain_bounds = $pb:expr $(,)?) => {
        $crate::solver_type!(
            $model; nx = $nx, nu = $nu, ny = $ny, nye = $ny, nsp = $nsp, nsb = $nsb, nic = $nic,
            n = $n, a_constant = $a, b_constant = $b, state_outputs = $so, plain_bounds = $pb,
        )
    };
    ($model:ty; nx = $nx:expr, nu = $nu:expr, ny = $ny:expr, nye = $nye:expr, nsp = $nsp:expr,
     nsb = $nsb:expr, nic = $nic:expr, n = $n:expr,
     a_constant = $a:expr, b_constant = $b:expr, state_outputs = $so:expr $(,)?) => {
        $crate::solver_type!(
            $model; nx = $nx, nu = $nu, ny = $ny, nye = $nye, nsp = $nsp, nsb = $nsb, nic = $nic,
            n = $n, a_constant = $a, b_constant = $b, state_outputs = $so, plain_bounds = true,
        )
    };
    ($model:ty; nx = $nx:expr, nu = $nu:expr, ny = $ny:expr, nye = $nye:expr, nsp = $nsp:expr,
     nsb = $nsb:expr, nic = $nic:expr, n = $n:expr,
     a_constant = $a:expr, b_constant = $b:expr, state_outputs = $so:expr,
     plain_bounds = $pb:expr $(,)?) => {
        $crate::Solver<
            $model,
            { $nx },
            { $nu },
            { $ny },
            { $nsp },
            { $nsb },
            { $nic },
            { $n },
            { $n + 1 },
            { $nx + $nu },
            { $n * $nu },
            { $nsb * ($n + 1) },
            { $nic * $n },
            { $nsb * ($n + 1) + $nic * $n },
            { 2 * ($n * $nu) + 2 * ($nsb * ($n + 1)) + 2 * ($nic * $n) },
            { $n * $nu + $nsb * ($n + 1) },
            { ($n * $nu + $nsb * ($n + 1)) * ($n * $nu + $nsb * ($n + 1) + 1) / 2 },
            { if $crate::linear_path($a, $b, $so, $pb) { $n * $nu } else { 0 } },
            { if $crate::constant_a_tables($a, $b, $so,
                $crate::solver_type!(@stage_weights $model; $nx, $nu, $ny, $nsp, $nsb, $nic, $nye), $nsb, $nx)
                { $n * ($n + 1) / 2 } else { 0 } },
            { if $crate::constant_a_tables($a, $b, $so,
                $crate::solver_type!(@stage_weights $model; $nx, $nu, $ny, $nsp, $nsb, $nic, $nye), $nsb, $nx)
                { $n } else { 0 } },
            { if $so { 0 } else { $n } },
            { if $pb { 0 } else { $n + 1 } },
            { if $crate::solver_type!(@stage_weights $model; $nx, $nu, $ny, $nsp, $nsb, $nic, $nye) { $n + 1 } else { 0 } },
            { $nye },
            { if $so { 0 } else { 1 } },
        >
    };
    (@stage_weights $model:ty; $nx:expr, $nu:expr, $ny:expr, $nsp:expr, $nsb:expr, $nic:expr, $nye:expr) => {
        <$model as $crate::Model<{ $nx }, { $nu }, { $ny }, { $nsp }, { $nsb }, { $nic }, { $nx + $nu }, { $nye }>>::STAGE_WEIGHTS
    };
    ($model:ty; nx = $nx:expr, nu = $nu:expr, ny = $ny:expr, nsp = $nsp:expr,
     nsb = $nsb:expr, nic = $nic:expr, n = $n:expr,
     a_constant = $a:expr, b_constant = $b:expr, state_outputs = $so:expr $(,)?) => {
        $crate::solver_type!(
            $model; nx = $nx, nu = $nu, ny = $ny, nsp = $nsp, nsb = $nsb, nic = $nic, n = $n,
            a_constant = $a, b_constant = $b, state_outputs = $so, plain_bounds = true,
        )
    };
    ($model:ty; nx = $nx:expr, nu = $nu:expr, ny = $ny:expr, nsp = $nsp:expr,
     nsb = $nsb:expr, nic = $nic:expr, n = $n:expr,
     a_constant = $a:expr, b_constant = $b:expr, plain_bounds = $pb:expr $(,)?) => {
        $crate::solver_type!(
            $model; nx = $nx, nu = $nu, ny = $ny, nsp = $nsp, nsb = $nsb, nic = $nic, n = $n,
            a_constant = $a, b_constant = $b, state_outputs = true, plain_bounds = $pb,
        )
    };
    ($model:ty; nx = $nx:expr, nu = $nu:expr, ny = $ny:expr, nsp = $nsp:expr,
     nsb = $nsb:expr, nic = $nic:expr, n = $n:expr,
     a_constant = $a:expr, b_constant = $b:expr $(,)?) => {
        $crate::solver_type!(
            $model; nx = $nx, nu = $nu, ny = $ny, nsp = $nsp, nsb = $nsb, nic = $nic, n = $n,
            a_constant = $a, b_constant = $b, state_outputs = true, plain_bounds = true,
        )
    };
}

/// Whether a problem takes the constant-A path: A constant, B varying, no
/// state bounds and at most 4 states. There the output sensitivities are
/// G_k[:, j] = C A^{k-j-1} B_j, so
///   H_ab = 2 B_a' M_ab B_b,  M_ab = sum_{k > a} W_k (C A^{k-a-1})' (C A^{k-b-1})  (a >= b)
/// with the NX x NX tables M_ab computed once per A and weights, and the
/// gradient by the adjoint recursion; no sensitivities are propagated.
pub const fn constant_a_path(a_constant: bool, b_constant: bool, nsb: usize, nx: usize) -> bool {
    a_constant && !b_constant && nsb == 0 && nx <= 4
}

/// Whether a model's solver keeps the constant-A path's tables: the path
/// applies ([`constant_a_path`]) and the outputs are states weighted alike
/// at every stage. `Solver::ACF`, [`solver_type!`]'s table sizes and
/// [`solver_bytes`] all ask this one function.
pub const fn constant_a_tables(
    a_constant: bool,
    b_constant: bool,
    state_outputs: bool,
    stage_weights: bool,
    nsb: usize,
    nx: usize,
) -> bool {
    state_outputs && !stage_weights && constant_a_path(a_constant, b_constant, nsb, nx)
}

/// Whether a model is linear for the solver: A and B constant, the outputs
/// states and the bounds plain, so the condensed Hessian does not depend on
/// the iterate (its inverse is kept: [`solver_type!`]'s `HINV_N = N NU`).
pub const fn linear_path(
    a_constant: bool,
    b_constant: bool,
    state_outputs: bool,
    plain_bounds: bool,
) -> bool {
    a_constant && b_constant && state_outputs && plain_bounds
}

/// Static storage for one value (a solver), handed out once: a solver in
/// caller-owned memory without `static mut`.
///
/// ```ignore
/// static STORAGE: Storage<CnmpcF> = Storage::new();
/// let slot = STORAGE.take().expect("taken once");
/// let solver = CnmpcF::init_in(slot, params, data, options);
/// ```
pub struct Storage<T> {
    cell: core::cell::UnsafeCell<core::mem::MaybeUninit<T>>,
    taken: core::sync::atomic::AtomicBool,
}

// SAFETY: the cell is handed out at most once (`take`), to one thread.
unsafe impl<T: Send> Sync for Storage<T> {}

impl<T> Storage<T> {
    /// Empty storage, for a `static`.
    pub const fn new() -> Self {
        Storage {
            cell: core::cell::UnsafeCell::new(core::mem::MaybeUninit::uninit()),
            taken: core::sync::atomic::AtomicBool::new(false),
        }
    }

    /// The storage, the first time only; `None` afterwards.
    #[allow(clippy::mut_from_ref)] // unique: `taken` guards it
    pub fn take(&'static self) -> Option<&'static mut core::mem::MaybeUninit<T>> {
        if self.taken.swap(true, core::sync::atomic::Ordering::AcqRel) {
            None
        } else {
            // SAFETY: `taken` makes this the only reference ever handed out.
            Some(unsafe { &mut *self.cell.get() })
        }
    }
}

impl<T> Default for Storage<T> {
    fn default() -> Self {
        Self::new()
    }
}

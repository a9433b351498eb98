//! The solver's memory from its sizes, without the types: the
//! `#[repr(C)]` layout of [`crate::Solver`] and its parts, field by field in
//! declaration order, as a `const fn`. A generator that writes a module's
//! header states it without compiling the module; a generated module
//! asserts at compile time that it equals `size_of` (see [`solver_bytes`]).

use crate::options::{Options, MERIT_MEMORY_MAX};
use core::mem::{align_of, size_of};

/// The sizes a solver's memory depends on: the declared ones (the derived
/// ones follow as in [`crate::solver_type!`]) and the set-up parameters'
/// size and alignment (`size_of`/`align_of` of the model's `Params`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MemorySizes {
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Outputs.
    pub ny: usize,
    /// Terminal outputs (`ny` unless declared apart).
    pub nye: usize,
    /// Per-stage parameters.
    pub nsp: usize,
    /// Bounded state components.
    pub nsb: usize,
    /// Input constraints.
    pub nic: usize,
    /// Horizon.
    pub n: usize,
    /// `Model::A_CONSTANT`.
    pub a_constant: bool,
    /// `Model::B_CONSTANT`.
    pub b_constant: bool,
    /// `Model::STATE_OUTPUTS` (false: outputs are expressions, `NYS = N`, `NYT = 1`).
    pub state_outputs: bool,
    /// `Model::PLAIN_BOUNDS` (false: path constraints, `NCS = N + 1`).
    pub plain_bounds: bool,
    /// `Model::STAGE_WEIGHTS` (true: weights per stage, `NWS = N + 1`).
    pub stage_weights: bool,
    /// `size_of` of the model's `Params`.
    pub params_bytes: usize,
    /// `align_of` of the model's `Params`.
    pub params_align: usize,
}

impl MemorySizes {
    /// The parameters of a generated module: a `#[repr(C)]` struct of `np` `f64`s.
    pub const fn f64_params(np: usize) -> (usize, usize) {
        if np == 0 {
            (0, 1)
        } else {
            (np * size_of::<f64>(), align_of::<f64>())
        }
    }
}

/// A `#[repr(C)]` struct's layout, built field by field.
#[derive(Clone, Copy)]
struct Layout {
    size: usize,
    align: usize,
}

const fn round_up(v: usize, align: usize) -> usize {
    v.div_ceil(align) * align
}

impl Layout {
    const fn new() -> Self {
        Layout { size: 0, align: 1 }
    }

    /// One field of `size` bytes aligned to `align`.
    const fn field(self, size: usize, align: usize) -> Self {
        Layout {
            size: round_up(self.size, align) + size,
            align: if align > self.align {
                align
            } else {
                self.align
            },
        }
    }

    /// An array of `n` `f64`s.
    const fn f64s(self, n: usize) -> Self {
        self.field(n * size_of::<f64>(), align_of::<f64>())
    }

    /// An array of `n` `usize`s.
    const fn usizes(self, n: usize) -> Self {
        self.field(n * size_of::<usize>(), align_of::<usize>())
    }

    /// An array of `n` one-byte values (`bool`, `i8`, the validity states).
    const fn bytes(self, n: usize) -> Self {
        self.field(n, 1)
    }

    /// A nested struct.
    const fn part(self, p: Layout) -> Self {
        self.field(p.bytes_total(), p.align)
    }

    /// The struct's size: its end rounded up to its alignment.
    const fn bytes_total(self) -> usize {
        round_up(self.size, self.align)
    }
}

/// The memory of the solver of a problem of these sizes in bytes:
/// `size_of::<Solver<..>>()` on this target (every generated module checks
/// so at compile time, and the library's tests on hand-written models).
pub const fn solver_bytes(s: &MemorySizes) -> usize {
    let (nx, nu, ny, nsp, nsb, nic, n) = (s.nx, s.nu, s.ny, s.nsp, s.nsb, s.nic, s.n);
    let nye = s.nye;
    let _ = nsp;
    // The derived sizes, as `solver_type!` computes them.
    let n1 = n + 1;
    let nz = nx + nu;
    let nv = n * nu;
    let nrb = nsb * n1;
    let nri = nic * n;
    let nr = nrb + nri;
    let ncon = 2 * nv + 2 * nrb + 2 * nri;
    let nact = nv + nrb;
    let nldl = nact * (nact + 1) / 2;
    let hinv_n = if crate::linear_path(s.a_constant, s.b_constant, s.state_outputs, s.plain_bounds)
    {
        nv
    } else {
        0
    };
    let acf = crate::constant_a_tables(
        s.a_constant,
        s.b_constant,
        s.state_outputs,
        s.stage_weights,
        nsb,
        nx,
    );
    let nam = if acf { n * (n + 1) / 2 } else { 0 };
    let nap = if acf { n } else { 0 };
    let aa = crate::AA_MAX;
    let nys = if s.state_outputs { 0 } else { n };
    let nyt = if s.state_outputs { 0 } else { 1 };
    let ncs = if s.plain_bounds { 0 } else { n1 };
    let nws = if s.stage_weights { n1 } else { 0 };

    // `model::OcpData`
    let data = Layout::new()
        .f64s(ny)
        .f64s(nye)
        .f64s(nu)
        .f64s(nu)
        .f64s(nu)
        .f64s(nu)
        .f64s(nsb)
        .f64s(nsb)
        .bytes(nsb)
        .f64s(nsb)
        .f64s(nsb)
        .usizes(1)
        .f64s(nic)
        .f64s(nic);
    // `model::InputConstraints`
    let ic = Layout::new().f64s(nic * nu).f64s(nic).f64s(nic).f64s(nic);
    // `condensing::Linearisation`
    let lin = Layout::new()
        .f64s(n * nx * nx)
        .f64s(n * nx * nu)
        .f64s(2 * nx * nv)
        .f64s(nv * nv)
        .f64s(nv)
        .f64s(n1 * nx)
        .f64s(nys * ny * nz)
        .f64s(nys * ny)
        .f64s(nyt * nye * nz)
        .f64s(nyt * nye)
        .f64s(ncs * nsb)
        .f64s(ncs * nsb * nz)
        .f64s(n * nx * nu)
        .f64s(n * nu * nu)
        .bytes(1)
        .bytes(1)
        .bytes(1)
        .bytes(1)
        .bytes(1)
        .bytes(1);
    // `condensing::ConstantA`
    let acf_part = Layout::new()
        .f64s(nam * nx * nx)
        .f64s(nx * nx)
        .bytes(1)
        .bytes(1)
        .f64s(nap * nx * nu)
        .f64s(nap * nu * nu)
        .bytes(1);
    // `condensing::HessianFactor`
    let hfac = Layout::new()
        .f64s(nv * nv)
        .f64s(nv)
        .bytes(1)
        .f64s(hinv_n * nv)
        .bytes(1);
    // `regularisation::ExactHessian`
    let exact = Layout::new()
        .f64s(n * nz * nz)
        .f64s(n * nz * nz)
        .bytes(1)
        .bytes(1)
        .bytes(1)
        .bytes(1)
        .bytes(1);
    // `regularisation::Augmentation`
    let aug = Layout::new().bytes(1).usizes(1).usizes(nact).f64s(nact);
    // `regularisation::Damping`
    let lm = Layout::new().f64s(1).f64s(1);
    // `qp::QpData`
    let qp = Layout::new()
        .f64s(nv)
        .f64s(nv)
        .f64s(nv)
        .f64s(nr * nv)
        .f64s(nr)
        .f64s(nr)
        .bytes(nr)
        .bytes(nr)
        .f64s(nr)
        .f64s(nr)
        .f64s(nv)
        .f64s(nv)
        .f64s(nr)
        .f64s(ncon)
        .f64s(nr)
        .f64s(1)
        .f64s(1)
        .bytes(1)
        .bytes(1);
    // `qp::NormalCache`
    let normals = Layout::new()
        .f64s(nv * nv)
        .f64s(nv * nv)
        .bytes(nv)
        .f64s(nr * nv)
        .f64s(nr * nv)
        .bytes(nr);
    // `qp::WorkingSet`
    let ws = Layout::new()
        .usizes(nact)
        .bytes(nact)
        .f64s(nact)
        .f64s(nact)
        .f64s(nact)
        .usizes(1)
        .bytes(ncon)
        .f64s(nldl)
        .f64s(nact);
    // `face::FaceCache`
    let face = Layout::new()
        .bytes(1)
        .bytes(nv)
        .f64s(1)
        .usizes(1)
        .usizes(nv)
        .f64s(nv * nv)
        .f64s(nv)
        .f64s(nrb * nv)
        .usizes(nrb)
        .bytes(nrb)
        .f64s(nrb * nrb);
    // `anderson::Anderson`
    let anderson = Layout::new()
        .f64s(n * nu)
        .f64s(aa * nv)
        .f64s(aa * nv)
        .usizes(1)
        .f64s(nv)
        .f64s(nv)
        .bytes(1);
    // `solver::Solver`
    Layout::new()
        .field(0, 1)
        .field(s.params_bytes, s.params_align)
        .part(data)
        .field(size_of::<Options>(), align_of::<Options>())
        .part(
            Layout::new()
                .f64s(nws * ny)
                .f64s(nws * nu)
                .f64s(nws * nu)
                .f64s(nyt * nye),
        )
        .f64s(n * nu)
        .f64s(n1 * nx)
        .f64s(n1 * nsb)
        .f64s(n * nu)
        .f64s(n1 * nsb)
        .f64s(n * nic)
        .f64s(n * nu)
        .f64s(n1 * nx)
        .f64s(n * nu)
        .bytes(1)
        .f64s(1)
        .part(Layout::new().f64s(MERIT_MEMORY_MAX).usizes(1))
        .part(ic)
        .bytes(1)
        .bytes(nic)
        .part(lin)
        .part(acf_part)
        .part(hfac)
        .part(exact)
        .part(aug)
        .part(lm)
        .part(qp)
        .part(normals)
        .part(ws)
        .part(face)
        .part(anderson)
        .f64s(nv)
        .f64s(nact)
        .f64s(nact)
        .bytes_total()
}

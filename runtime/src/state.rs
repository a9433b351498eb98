//! State and input orderings.
//!
//! The full state is `[x, y, z, U, V, W, phi, theta, psi, P, Q, R]`:
//! position in the earth frame (z up, m), inertial velocity (m/s), Euler
//! angles roll, pitch, yaw (rad), body rates (rad/s). Every array of 12 in
//! this crate uses this order.

/// Number of states of the full model (4).
pub const NX: usize = 12;

/// The full state of equation (4), in the order of this module's constants.
pub type State = [f64; NX];

/// Index of `x` (m).
pub const X: usize = 0;
/// Index of `y` (m).
pub const Y: usize = 1;
/// Index of `z` (m, up).
pub const Z: usize = 2;
/// Index of `U = dx/dt` (m/s).
pub const U: usize = 3;
/// Index of `V = dy/dt` (m/s).
pub const V: usize = 4;
/// Index of `W = dz/dt` (m/s).
pub const W: usize = 5;
/// Index of the roll angle `phi` (rad).
pub const PHI: usize = 6;
/// Index of the pitch angle `theta` (rad).
pub const THETA: usize = 7;
/// Index of the yaw angle `psi` (rad).
pub const PSI: usize = 8;
/// Index of the roll rate `P` (rad/s).
pub const P: usize = 9;
/// Index of the pitch rate `Q` (rad/s).
pub const Q: usize = 10;
/// Index of the yaw rate `R` (rad/s).
pub const R: usize = 11;

/// Names of the state components, in order.
pub const STATE_NAMES: [&str; NX] = [
    "x", "y", "z", "U", "V", "W", "phi", "theta", "psi", "P", "Q", "R",
];

/// The controller output `(T, Mphi, Mtheta, Mpsi)` of equation (5).
pub mod wrench {
    /// Number of wrench components.
    pub const NU: usize = 4;
    /// Thrust and moments `[T, Mphi, Mtheta, Mpsi]` (N, N m, N m, N m).
    pub type Wrench = [f64; NU];
    /// Index of the total thrust `T` (N).
    pub const T: usize = 0;
    /// Index of the roll moment `Mphi` (N m).
    pub const MPHI: usize = 1;
    /// Index of the pitch moment `Mtheta` (N m).
    pub const MTHETA: usize = 2;
    /// Index of the yaw moment `Mpsi` (N m).
    pub const MPSI: usize = 3;
    /// Names of the wrench components, in order.
    pub const NAMES: [&str; NU] = ["T", "Mphi", "Mtheta", "Mpsi"];
}

/// A state at rest at `position`, level, heading `psi`.
pub fn at_rest(position: [f64; 3], psi: f64) -> State {
    let mut s = [0.0; NX];
    s[X] = position[0];
    s[Y] = position[1];
    s[Z] = position[2];
    s[PSI] = psi;
    s
}

//! The validity states the parts of the method keep of what they store
//! (a factor, a cache entry, a table), with their transitions.
//!
//! Each is `#[repr(u8)]` with a variant at discriminant 0, so that the
//! zero fill of `Solver::init_in` is a valid value of it.

/// Whether a stored value (a cache entry, a table, a factor's by-product)
/// is that of the data it is computed from.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
#[repr(u8)]
pub(crate) enum Validity {
    /// Not computed since its data changed (the state after set-up).
    Stale = 0,
    /// Computed from the current data.
    Current = 1,
}

impl Validity {
    /// `Current` if `current`, else `Stale`.
    #[inline]
    pub(crate) fn when(current: bool) -> Self {
        if current {
            Validity::Current
        } else {
            Validity::Stale
        }
    }

    /// The stored value is that of the current data.
    #[inline]
    pub(crate) fn is_current(self) -> bool {
        self == Validity::Current
    }

    /// Its data changed.
    #[inline]
    pub(crate) fn invalidate(&mut self) {
        *self = Validity::Stale;
    }

    /// It was computed from the current data.
    #[inline]
    pub(crate) fn mark_current(&mut self) {
        *self = Validity::Current;
    }
}

/// The factor of the condensed Hessian: whether one is in store (usable by
/// the QP) and whether the Hessian changed since it was made.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
#[repr(u8)]
pub(crate) enum FactorState {
    /// No usable factor, and the Hessian has not changed since the last
    /// factorisation, which failed.
    Failed = 0,
    /// No usable factor; the Hessian is to be factored (the state after set-up).
    Missing = 1,
    /// The factor of the current Hessian.
    Current = 2,
    /// A usable factor of an earlier Hessian (reused after a small step).
    Stale = 3,
}

impl FactorState {
    /// A factor is in store for the QP.
    #[inline]
    pub(crate) fn is_usable(self) -> bool {
        matches!(self, FactorState::Current | FactorState::Stale)
    }

    /// The Hessian changed since the factor in store (if any) was made.
    #[inline]
    pub(crate) fn is_stale(self) -> bool {
        matches!(self, FactorState::Missing | FactorState::Stale)
    }

    /// The Hessian changed.
    #[inline]
    pub(crate) fn hessian_changed(&mut self) {
        *self = if self.is_usable() {
            FactorState::Stale
        } else {
            FactorState::Missing
        };
    }

    /// The factor in store is taken as that of the current Hessian (it is
    /// about to be made, or it is reused).
    #[inline]
    pub(crate) fn mark_current(&mut self) {
        *self = if self.is_usable() {
            FactorState::Current
        } else {
            FactorState::Failed
        };
    }

    /// The factor in store is dropped (a factorisation starts, or the data changed).
    #[inline]
    pub(crate) fn discard(&mut self) {
        *self = if self.is_stale() {
            FactorState::Missing
        } else {
            FactorState::Failed
        };
    }

    /// A factorisation succeeded.
    #[inline]
    pub(crate) fn factored(&mut self) {
        *self = if self.is_stale() {
            FactorState::Stale
        } else {
            FactorState::Current
        };
    }
}

/// What factor of the constant-A path's Hessian is in store.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
#[repr(u8)]
pub(crate) enum AcfFactor {
    /// None of this path's (the state after set-up).
    None = 0,
    /// The Gauss-Newton Hessian's.
    GaussNewton = 1,
    /// The Gauss-Newton Hessian plus the exact Hessian's W_uu,k.
    Exact = 2,
}

/// Where the next solve starts from.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
#[repr(u8)]
pub(crate) enum WarmStart {
    /// From the reference inputs, with an empty working set (the state after set-up).
    Cold = 0,
    /// From the caller's initial guess.
    Guess = 1,
    /// From the last solution, shifted by one stage.
    Solution = 2,
}

impl WarmStart {
    /// The last solution is not one to start from (a failed solve); a
    /// caller's guess stays.
    #[inline]
    pub(crate) fn forget_solution(&mut self) {
        if *self == WarmStart::Solution {
            *self = WarmStart::Cold;
        }
    }
}

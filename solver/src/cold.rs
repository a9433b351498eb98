//! A cold start's first QPs without the soft rows (`Options::soft_rows_after`):
//! the cost and the hard constraints set the route before the soft rows'
//! penalties, linearised where the iterates will not stay, can pick it.

/// The soft rows' penalties (c1, c2), one of each per row.
pub(crate) type SoftPenalties<const NSB: usize> = ([f64; NSB], [f64; NSB]);

impl_solver! {
    /// Set the soft rows' penalties `c1`, `c2` to zero for the first QPs of a
    /// cold solve; returns the declared ones, which `soft_rows_back` puts back.
    pub(crate) fn soft_rows_off(&mut self) -> SoftPenalties<NSB> {
        let declared = (self.data.soft_l1, self.data.soft_l2);
        self.data.soft_l1 = [0.0; NSB];
        self.data.soft_l2 = [0.0; NSB];
        declared
    }

    /// Put the declared soft penalties back. The working set is cleared (its
    /// soft rows' modes belong to the zero penalties) and the merit memory too
    /// (its merits are of the problem without them).
    pub(crate) fn soft_rows_back(&mut self, declared: &SoftPenalties<NSB>) {
        self.data.soft_l1 = declared.0;
        self.data.soft_l2 = declared.1;
        self.clear_working_set();
        self.merits.clear();
    }
}

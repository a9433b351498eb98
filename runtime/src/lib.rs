//! dnmpc runtime.

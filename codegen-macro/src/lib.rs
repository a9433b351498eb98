//! The `ocp!` macro.

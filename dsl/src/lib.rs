//! dnmpc's model DSL.

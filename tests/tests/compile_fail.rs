//! Each DSL mistake is a compile error pointing at the offending span (among
//! them input constraints that depend on a state or are not affine in the inputs).
//! The expected messages live beside the cases in `tests/ui/*.stderr`
//! (regenerate them with `TRYBUILD=overwrite cargo test -p dnmpc-tests --test compile_fail`).

#[test]
fn dsl_mistakes_are_compile_errors() {
    let t = trybuild::TestCases::new();
    t.compile_fail("ui/*.rs");
}

//! Each DSL mistake is a compile error pointing at the offending span (among
//! them constraints of the inputs or stage parameters at the terminal stage,
//! where there are none).
//! The expected messages live beside the cases in `tests/ui/*.stderr`
//! (regenerate them with `TRYBUILD=overwrite cargo test -p dnmpc-tests --test compile_fail`).

#[test]
fn dsl_mistakes_are_compile_errors() {
    let t = trybuild::TestCases::new();
    t.compile_fail("ui/*.rs");
}

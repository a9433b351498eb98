//! The `ocp!` procedural macro of dnmpc.
//!
//! `ocp! { name: ZAgent, states: [z, W], ... }` reads a declaration in the
//! DSL of [`dnmpc_dsl::parse`] and expands to
//! `pub mod z_agent { ... } pub use z_agent::ZAgent;`: the module that
//! `dnmpc codegen` writes to `generated/src/z_agent.rs`, token for token —
//! sizes as constants, the discrete dynamics and their exact Jacobians as
//! straight-line code on fixed-size arrays, the cost's pieces, and the
//! generated solver (`ZAgent` is its type). The expansion uses `core` only.
//!
//! A mistake in the declaration is a compile error at the offending span.
#![warn(missing_docs)]

use proc_macro::TokenStream;

/// Expands a DSL declaration into its specialised, `core`-only module.
#[proc_macro]
pub fn ocp(input: TokenStream) -> TokenStream {
    match dnmpc_dsl::expand(input.into()) {
        Ok(tokens) => tokens.into(),
        Err(error) => error.to_compile_error().into(),
    }
}

//! Settings: every value of SPEC.md, with the paper's defaults, settable from
//! a TOML file and from `--set key=value` (dotted keys).
//!
//! - [`schema`]: the sections, their defaults, and one doc comment per
//!   field, which `dnmpc config --print` writes above the field;
//! - [`overlay`]: the layers, last wins: defaults, then `--config FILE`,
//!   then each `--set key=value` in order ([`ConfigSource`]); unknown keys
//!   are errors at every layer;
//! - [`validate`]: the range checks, one-line errors naming the field;
//! - [`derived`]: the plant's derived constants ([`Derived`]);
//! - [`print`](mod@print): the settings as commented TOML.
//!
//! # Adding a section
//! 1. Declare it with `section!` in [`schema`]: each field with its doc
//!    comment (unit, meaning, equation; printed by `dnmpc config --print`)
//!    and its default, `pub name: Type = value,` (a field without a doc
//!    comment does not compile).
//! 2. Add it as a field of [`Settings`].
//! 3. Add range checks to [`Settings::validate`].

pub mod derived;
pub mod overlay;
pub mod print;
pub mod schema;
pub mod validate;

pub use derived::Derived;
pub use overlay::{leaf_keys, ConfigSource};
pub use schema::*;
pub use validate::{ratio, MAX_DURATION};

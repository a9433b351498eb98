//! dnmpc's model DSL: the language, its maths, and the one generator.
//!
//! A user declares an optimal control problem — states, inputs, parameters,
//! continuous dynamics, a discretisation, a least-squares cost and bounds —
//! in the DSL described in [`parse`]. [`generate`] checks the declaration,
//! discretises and differentiates the dynamics symbolically ([`sym`]) and
//! renders one self-contained, `core`-only Rust module through the tera
//! templates in `dsl/templates/` ([`emit`]). The `ocp!` macro of
//! `dnmpc-codegen-macro` and `dnmpc codegen` both call it, so what the macro
//! expands to is exactly the text checked into `generated/`.
#![warn(missing_docs)]

pub mod emit;
pub mod model;
pub mod parse;
pub mod sym;

use std::io::Write;
use std::process::{Command, Stdio};

use proc_macro2::TokenStream;

pub use emit::{render, RenderError};
pub use model::Ocp;
pub use parse::{parse_str, parse_tokens};

/// Checks a declaration and renders its module text (unformatted).
pub fn generate(tokens: TokenStream) -> syn::Result<(Ocp, String)> {
    let ocp = parse_tokens(tokens)?;
    let text = render(&ocp).map_err(|e| syn::Error::new(proc_macro2::Span::call_site(), e))?;
    Ok((ocp, text))
}

/// What the `ocp!` macro expands to: `pub mod <snake_name> { <module text> }`
/// followed by `pub use <snake_name>::<Name>;`.
pub fn expand(tokens: TokenStream) -> syn::Result<TokenStream> {
    let (ocp, text) = generate(tokens)?;
    let body: TokenStream = text.parse().map_err(|e: proc_macro2::LexError| {
        syn::Error::new(
            proc_macro2::Span::call_site(),
            format!("dnmpc rendered code that does not lex (a dnmpc bug): {e}"),
        )
    })?;
    let module = syn::Ident::new(&ocp.module, proc_macro2::Span::call_site());
    let name = syn::Ident::new(&ocp.name, proc_macro2::Span::call_site());
    // Every token of the expansion carries the call site's span, so clippy's
    // line-based `possible_missing_comma` sees each multi-line array element
    // as one line; the same text from `generated/` passes it.
    Ok(quote::quote! {
        #[allow(dead_code, clippy::possible_missing_comma)]
        pub mod #module { #body }
        pub use #module::#name;
    })
}

/// An error of [`generate_file`]: the declaration's own mistake, with its
/// line and column, or a failure of the formatter.
#[derive(Debug)]
pub enum FileError {
    /// The declaration is wrong; `line` and `column` are 1-based.
    Declaration {
        /// 1-based line of the offending token.
        line: usize,
        /// 1-based column of the offending token.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// Rendering failed (a dnmpc bug).
    Render(String),
    /// rustfmt could not be run or rejected the text.
    Format(String),
}

impl std::fmt::Display for FileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FileError::Declaration {
                line,
                column,
                message,
            } => write!(f, "{line}:{column}: {message}"),
            FileError::Render(m) => write!(f, "{m}"),
            FileError::Format(m) => write!(f, "rustfmt: {m}"),
        }
    }
}

impl std::error::Error for FileError {}

/// Renders the module of a `.ocp` declaration file and formats it with
/// rustfmt: the text `dnmpc codegen` writes into `generated/src/`.
pub fn generate_file(source: &str) -> Result<(Ocp, String), FileError> {
    let ocp = parse_str(source).map_err(|e| {
        let start = e.span().start();
        FileError::Declaration {
            line: start.line,
            column: start.column + 1,
            message: e.to_string(),
        }
    })?;
    let text = render(&ocp).map_err(|e| FileError::Render(e.to_string()))?;
    Ok((ocp, rustfmt(&text)?))
}

/// Formats Rust source with the toolchain's rustfmt (edition 2021, default
/// style), through standard input and output.
pub fn rustfmt(text: &str) -> Result<String, FileError> {
    let mut child = Command::new(std::env::var("RUSTFMT").unwrap_or_else(|_| "rustfmt".into()))
        .args(["--edition", "2021", "--emit", "stdout", "--quiet"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| {
            FileError::Format(format!(
                "cannot start rustfmt ({e}); install it with `rustup component add rustfmt`"
            ))
        })?;
    child
        .stdin
        .take()
        .ok_or_else(|| FileError::Format("no stdin".into()))?
        .write_all(text.as_bytes())
        .map_err(|e| FileError::Format(e.to_string()))?;
    let out = child
        .wait_with_output()
        .map_err(|e| FileError::Format(e.to_string()))?;
    if !out.status.success() {
        return Err(FileError::Format(
            String::from_utf8_lossy(&out.stderr).into_owned(),
        ));
    }
    String::from_utf8(out.stdout).map_err(|e| FileError::Format(e.to_string()))
}

/// The header of `generated/src/lib.rs`, listing the generated modules.
pub fn generated_lib(modules: &[(String, String)]) -> String {
    let mut s = String::from(
        "//! The paper's prediction models, generated by dnmpc from the declarations in\n\
         //! `generated/models/*.ocp`. Do not edit: run `cargo run --release -- codegen`.\n\
         //!\n\
         //! Each module is self-contained and uses `core` only.\n\
         #![no_std]\n\n",
    );
    for (module, name) in modules {
        s.push_str(&format!("pub mod {module};\npub use {module}::{name};\n"));
    }
    s
}

/// Renders the whole `generated/` crate from its declarations: for every
/// `models/<name>.ocp` (in name order) the formatted module
/// `src/<module>.rs`, and `src/lib.rs` listing them. Returns the paths
/// (relative to `generated_dir`) with their contents; writes nothing.
pub fn render_tree(
    generated_dir: &std::path::Path,
) -> Result<Vec<(std::path::PathBuf, String)>, String> {
    let models = generated_dir.join("models");
    let mut files: Vec<std::path::PathBuf> = std::fs::read_dir(&models)
        .map_err(|e| format!("{}: {e}", models.display()))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ocp"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(format!("{}: no .ocp declarations", models.display()));
    }
    let mut out = Vec::new();
    let mut modules = Vec::new();
    for path in files {
        let source =
            std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let (ocp, text) = generate_file(&source).map_err(|e| format!("{}:{e}", path.display()))?;
        out.push((
            std::path::PathBuf::from("src").join(format!("{}.rs", ocp.module)),
            text,
        ));
        modules.push((ocp.module, ocp.name));
    }
    let lib = rustfmt(&generated_lib(&modules)).map_err(|e| e.to_string())?;
    out.push((std::path::PathBuf::from("src/lib.rs"), lib));
    Ok(out)
}

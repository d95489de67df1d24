//! The integration test binary: one module per area (STYLE.md §10).
//! Tolerances are stated where they are used.

mod suite;

#[path = "support/logbuilder.rs"]
mod logbuilder;

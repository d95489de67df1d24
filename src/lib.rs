//! `bedload`: the multiple-particle-tracing model of the bed-load layer
//! (Gotoh, Tsujimoto & Nakagawa), recorded into MCAP logs and analysed from them.

#[cfg(feature = "analysis")]
pub mod analysis;
#[cfg(feature = "analysis")]
pub mod cli;
pub mod config;
pub mod formulas;
pub mod log;
pub mod output;
pub mod physics;
pub mod plan;
pub mod record;
pub mod stage;
pub mod sweep;

/// The software name and version written into the header and metadata.
pub fn software() -> String {
    format!("bedload {}", env!("CARGO_PKG_VERSION"))
}

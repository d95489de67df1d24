//! `bedload config`: print the resolved config as commented TOML.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use crate::config::{Config, PRESETS};

/// Where the config comes from (shared by `record` and `config`).
#[derive(Debug, Clone, clap::Args)]
pub struct ConfigSource {
    /// Built-in preset (the help lists every one, from `config::PRESETS`).
    #[arg(long, default_value = "paper", help = preset_help(), long_help = preset_long_help())]
    pub preset: String,
    /// TOML file merged over the preset (see `bedload config`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override one field, e.g. `--set mpt.duration=300` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Seed of the run's random generator (overrides `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Number of MPT grains N, overriding the sizing (`sizing.n_particles`).
    #[arg(long, value_name = "N")]
    pub particles: Option<u32>,
    /// Length L of the MPT control volume, m, overriding the sizing (`sizing.length`).
    #[arg(long, value_name = "L")]
    pub length: Option<f64>,
}

/// The presets' names, for `--help`.
fn preset_help() -> String {
    let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
    format!("Built-in preset: {}", names.join(", "))
}

/// Each preset with what it is, for `--help`.
fn preset_long_help() -> String {
    let mut s = String::from("Built-in preset:");
    for (name, what) in PRESETS {
        s.push_str(&format!("\n  {name}: {what}"));
    }
    s
}

impl ConfigSource {
    /// Build and validate the config.
    pub fn resolve(&self) -> anyhow::Result<Config> {
        let text = match &self.config {
            Some(p) => Some(
                std::fs::read_to_string(p)
                    .with_context(|| format!("cannot read config file {}", p.display()))?,
            ),
            None => None,
        };
        let path = self
            .config
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        let mut overrides = self.overrides.clone();
        if let Some(s) = self.seed {
            overrides.push(format!("seed={s}"));
        }
        if let Some(n) = self.particles {
            overrides.push(format!("sizing.n_particles={n}"));
        }
        if let Some(l) = self.length {
            overrides.push(format!("sizing.length={l:?}"));
        }
        let cfg = Config::build(
            &self.preset,
            text.as_deref().map(|t| (path.as_str(), t)),
            &overrides,
        )?;
        Ok(cfg)
    }
}

/// Arguments of `bedload config`.
#[derive(Debug, clap::Args)]
pub struct ConfigArgs {
    /// Config source.
    #[command(flatten)]
    pub source: ConfigSource,
    /// Print the config reference instead (every field: unit, value per
    /// preset, MODEL.md section, what validation refuses), as Markdown:
    /// the text of docs/config.md.
    #[arg(long, conflicts_with_all = ["config", "overrides", "seed", "particles", "length"])]
    pub reference: bool,
}

/// Print the resolved config.
pub fn run(args: &ConfigArgs) -> anyhow::Result<ExitCode> {
    if args.reference {
        print!("{}", crate::config::reference::markdown());
        return Ok(ExitCode::SUCCESS);
    }
    let cfg = args.source.resolve()?;
    print!("{}", cfg.to_commented_toml());
    Ok(ExitCode::SUCCESS)
}

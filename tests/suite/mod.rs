mod analysis;
mod broad_phase;
mod cli;
mod combined;
mod common;
mod complete;
mod convert;
mod interop;
mod pin;
mod properties;
mod record_log;
mod robustness;
#[cfg(all(target_os = "linux", target_env = "gnu"))]
mod slurm;
mod startup;
mod sweep;
mod vectors;
mod viewer;

//! The physics of MODEL.md: flow, free flight, bed, collisions, boundary,
//! the step orchestrator and the stages. Nothing here knows of logs or files.

pub mod bed;
pub mod boundary;
pub mod collision;
pub mod column;
pub mod coupling;
pub mod exchange;
pub mod flow;
pub mod forces;
pub mod free_flight;
pub mod grain;
pub mod observer;
pub mod params;
pub mod sequence;
pub mod stages;
pub mod step;
pub mod system;
pub mod turbulence;

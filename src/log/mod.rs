//! The recorded log (`LOG-FORMAT.md`): message types, topic names, schemas,
//! scene messages and the MCAP writer. Nothing here knows the physics beyond
//! the message types.

pub mod complete;
pub mod convert;
pub mod encoding;
pub mod ended;
mod framing;
pub mod layout;
pub mod messages;
pub mod metadata;
pub mod reader;
pub mod repair;
pub mod run;
pub(crate) mod scene;
pub mod schemas;
pub mod summary;
pub mod topics;
pub mod verify;
pub mod writer;

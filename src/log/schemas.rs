//! The JSON Schemas of `schemas/`, embedded into every log's Schema records.

use super::topics::{
    SCHEMA_BED, SCHEMA_COLLISION, SCHEMA_FLOW, SCHEMA_PICKUP, SCHEMA_SCENE, SCHEMA_STATE,
};

/// `schemas/bedload.State.json`.
pub const STATE: &[u8] = include_bytes!("../../schemas/bedload.State.json");
/// `schemas/bedload.BedCollision.json`.
pub const BED_COLLISION: &[u8] = include_bytes!("../../schemas/bedload.BedCollision.json");
/// `schemas/bedload.Pickup.json`.
pub const PICKUP: &[u8] = include_bytes!("../../schemas/bedload.Pickup.json");
/// `schemas/bedload.ParticleCollision.json`.
pub const PARTICLE_COLLISION: &[u8] =
    include_bytes!("../../schemas/bedload.ParticleCollision.json");
/// `schemas/foxglove.SceneUpdate.json`, Foxglove's published schema, unedited.
pub const SCENE_UPDATE: &[u8] = include_bytes!("../../schemas/foxglove.SceneUpdate.json");

/// `schemas/bedload.FlowProfile.json`.
pub const FLOW_PROFILE: &[u8] = include_bytes!("../../schemas/bedload.FlowProfile.json");

/// Every schema by name: `(schema name, JSON Schema bytes)`.
pub const ALL: [(&str, &[u8]); 6] = [
    (SCHEMA_STATE, STATE),
    (SCHEMA_BED, BED_COLLISION),
    (SCHEMA_PICKUP, PICKUP),
    (SCHEMA_COLLISION, PARTICLE_COLLISION),
    (SCHEMA_SCENE, SCENE_UPDATE),
    (SCHEMA_FLOW, FLOW_PROFILE),
];

/// The schema bytes of a schema name.
pub fn by_name(name: &str) -> Option<&'static [u8]> {
    ALL.iter().find(|(n, _)| *n == name).map(|(_, b)| *b)
}

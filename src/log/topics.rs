//! Topic, schema and metadata names of `LOG-FORMAT.md`.

/// Log format version written into `bedload.run`.
pub const FORMAT_VERSION: &str = "1";

/// Message encoding of the data channels.
pub const MSGPACK: &str = "msgpack";
/// Message encoding of the scene channels.
pub const JSON: &str = "json";
/// Schema encoding of every channel.
pub const JSONSCHEMA: &str = "jsonschema";

/// Schema names.
pub const SCHEMA_STATE: &str = "bedload.State";
pub const SCHEMA_BED: &str = "bedload.BedCollision";
pub const SCHEMA_PICKUP: &str = "bedload.Pickup";
pub const SCHEMA_COLLISION: &str = "bedload.ParticleCollision";
pub const SCHEMA_SCENE: &str = "foxglove.SceneUpdate";
/// The coupled column (MODEL.md §12).
pub const SCHEMA_FLOW: &str = "bedload.FlowProfile";
/// Topic of the coupled column (MPT only).
pub const TOPIC_MPT_FLOW: &str = "/mpt/flow";
/// Viewer topic of the mean flow profile of a coupled run.
pub const TOPIC_MPT_SCENE_FLOW: &str = "/mpt/scene/flow";

/// Metadata record names.
pub const META_RUN: &str = "bedload.run";
pub const META_SIZING: &str = "bedload.sizing";

/// The two stages of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stage {
    /// Single-particle tracing.
    Spt,
    /// Multiple-particle tracing.
    Mpt,
}

impl Stage {
    /// Both stages, in the order they are recorded.
    pub const ALL: [Stage; 2] = [Stage::Spt, Stage::Mpt];

    /// `spt` or `mpt`.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Spt => "spt",
            Stage::Mpt => "mpt",
        }
    }

    /// The stage a topic or metadata name belongs to (`/spt/...`, `bedload.stage.mpt`).
    pub fn from_name(s: &str) -> Option<Stage> {
        match s {
            "spt" => Some(Stage::Spt),
            "mpt" => Some(Stage::Mpt),
            _ => None,
        }
    }

    /// `/STAGE/state`.
    pub fn state_topic(self) -> String {
        format!("/{}/state", self.name())
    }
    /// `/STAGE/bed`.
    pub fn bed_topic(self) -> String {
        format!("/{}/bed", self.name())
    }
    /// `/STAGE/pickup`.
    pub fn pickup_topic(self) -> String {
        format!("/{}/pickup", self.name())
    }
    /// `/mpt/collision` (only the MPT stage has particle collisions).
    pub fn collision_topic(self) -> String {
        format!("/{}/collision", self.name())
    }
    /// `/STAGE/scene/particles`.
    pub fn scene_particles_topic(self) -> String {
        format!("/{}/scene/particles", self.name())
    }
    /// `/STAGE/scene/bed`.
    pub fn scene_bed_topic(self) -> String {
        format!("/{}/scene/bed", self.name())
    }
    /// `bedload.stage.STAGE`.
    pub fn metadata_name(self) -> String {
        format!("bedload.stage.{}", self.name())
    }
}

/// `log_time` of a simulated time: `round(t · 1e9)` nanoseconds.
pub fn time_to_nanos(t: f64) -> u64 {
    (t * 1e9).round() as u64
}

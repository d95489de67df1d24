//! Topic, schema and metadata names of `LOG-FORMAT.md`.

/// Log format version written into `bedload.run`.
pub const FORMAT_VERSION: &str = "1";

/// Message encoding of the data channels.
pub const MSGPACK: &str = "msgpack";
/// Message encoding of the scene channels.
pub const JSON: &str = "json";
/// Schema encoding of every channel.
pub const JSONSCHEMA: &str = "jsonschema";

/// Schema of the per-step particle state.
pub const SCHEMA_STATE: &str = "bedload.State";
/// Schema of a bed contact.
pub const SCHEMA_BED: &str = "bedload.BedCollision";
/// Schema of a pick-up.
pub const SCHEMA_PICKUP: &str = "bedload.Pickup";
/// Schema of a particle–particle collision.
pub const SCHEMA_COLLISION: &str = "bedload.ParticleCollision";
/// Schema of the viewer channels (Foxglove's).
pub const SCHEMA_SCENE: &str = "foxglove.SceneUpdate";
/// The coupled column (MODEL.md §12).
pub const SCHEMA_FLOW: &str = "bedload.FlowProfile";
/// Topic of the coupled column (MPT only; `Stage::Mpt` + `flow`).
pub const TOPIC_MPT_FLOW: &str = "/mpt/flow";
/// Viewer topic of the mean flow profile of a coupled run.
pub const TOPIC_MPT_SCENE_FLOW: &str = "/mpt/scene/flow";
/// Viewer topic of the grains in motion of a run with entrainment and
/// deposition (MODEL.md §15; `scene::ExchangeCount`).
pub const TOPIC_MPT_SCENE_EXCHANGE: &str = "/mpt/scene/exchange";
/// Viewer channel of a graded run (MODEL.md §18): the grains in motion and
/// the transport rate per class at each particle frame.
pub const TOPIC_MPT_SCENE_CLASSES: &str = "/mpt/scene/classes";
/// Viewer topic of the running distributions of the MPT stage
/// (`scene::Distributions`).
pub const TOPIC_MPT_SCENE_DISTRIBUTIONS: &str = "/mpt/scene/distributions";

/// Metadata record of the run: format, software, seed, preset, config.
pub const META_RUN: &str = "bedload.run";
/// Metadata record of the MPT control volume's sizing (MODEL.md §8.2).
pub const META_SIZING: &str = "bedload.sizing";
/// How a run ended (an addition to format 1).
pub const META_END: &str = "bedload.end";
/// The class table and bed row of a graded sediment (MODEL.md §18; only
/// with more than one class), written before the MPT stage.
pub const META_GRAINS: &str = "bedload.grains";
/// Prefix of the per-stage metadata records (`bedload.stage.spt`, ...).
pub const META_STAGE_PREFIX: &str = "bedload.stage.";

/// Topic suffixes after `/STAGE/` (LOG-FORMAT.md, *Channels*).
const STATE: &str = "state";
const BED: &str = "bed";
const PICKUP: &str = "pickup";
const COLLISION: &str = "collision";
const FLOW: &str = "flow";
const SCENE: &str = "scene/";
const SCENE_PARTICLES: &str = "scene/particles";
const SCENE_BED: &str = "scene/bed";
const SCENE_PLOTS: &str = "scene/plots";
const SCENE_CONTACTS: &str = "scene/contacts";
const SCENE_COLLISIONS: &str = "scene/collisions";

/// What a channel carries, decided once from its topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TopicKind {
    /// `/STAGE/state`.
    State,
    /// `/STAGE/bed`.
    Bed,
    /// `/STAGE/pickup`.
    Pickup,
    /// `/mpt/collision`.
    Collision,
    /// `/mpt/flow` (the coupled column, MODEL.md §12).
    Flow,
    /// `/STAGE/scene/...` (viewer frames).
    Scene,
    /// Anything else.
    Other,
}

/// The stage and kind of a topic (the inverse of the `Stage::*_topic`
/// builders); a topic outside `/spt/` and `/mpt/` is `(None, Other)`.
pub fn classify(topic: &str) -> (Option<Stage>, TopicKind) {
    let mut parts = topic.trim_start_matches('/').splitn(2, '/');
    let Some(stage) = parts.next().and_then(Stage::from_name) else {
        return (None, TopicKind::Other);
    };
    let kind = match parts.next().unwrap_or("") {
        STATE => TopicKind::State,
        BED => TopicKind::Bed,
        PICKUP => TopicKind::Pickup,
        COLLISION => TopicKind::Collision,
        FLOW => TopicKind::Flow,
        r if r.starts_with(SCENE) => TopicKind::Scene,
        _ => TopicKind::Other,
    };
    (Some(stage), kind)
}

pub use crate::stage::Stage;

/// The names of a stage's topics and metadata record (LOG-FORMAT.md).
impl Stage {
    fn topic(self, suffix: &str) -> String {
        format!("/{}/{suffix}", self.name())
    }
    /// `/STAGE/state`.
    pub fn state_topic(self) -> String {
        self.topic(STATE)
    }
    /// `/STAGE/bed`.
    pub fn bed_topic(self) -> String {
        self.topic(BED)
    }
    /// `/STAGE/pickup`.
    pub fn pickup_topic(self) -> String {
        self.topic(PICKUP)
    }
    /// `/mpt/collision` (only the MPT stage has particle collisions).
    pub fn collision_topic(self) -> String {
        self.topic(COLLISION)
    }
    /// `/STAGE/scene/particles`.
    pub fn scene_particles_topic(self) -> String {
        self.topic(SCENE_PARTICLES)
    }
    /// `/STAGE/scene/bed`.
    pub fn scene_bed_topic(self) -> String {
        self.topic(SCENE_BED)
    }
    /// `/STAGE/scene/plots`: the plotted values of the particle frames,
    /// rounded (`scene::plots`).
    pub fn scene_plots_topic(self) -> String {
        self.topic(SCENE_PLOTS)
    }
    /// `/STAGE/scene/contacts`: the plotted values of the bed contacts,
    /// rounded (`scene::plots`).
    pub fn scene_contacts_topic(self) -> String {
        self.topic(SCENE_CONTACTS)
    }
    /// `/mpt/scene/collisions`: the plotted values of the particle
    /// collisions, rounded (`scene::plots`).
    pub fn scene_collisions_topic(self) -> String {
        self.topic(SCENE_COLLISIONS)
    }

    /// `bedload.stage.STAGE`.
    pub fn metadata_name(self) -> String {
        format!("{META_STAGE_PREFIX}{}", self.name())
    }
    /// The stage of a `bedload.stage.STAGE` metadata name.
    pub fn from_metadata_name(name: &str) -> Option<Stage> {
        name.strip_prefix(META_STAGE_PREFIX)
            .and_then(Stage::from_name)
    }
}

/// `log_time` of a simulated time: `round(t · 1e9)` nanoseconds.
pub fn time_to_nanos(t: f64) -> u64 {
    (t * 1e9).round() as u64
}

/// A simulated time for people, s: rounded to the log's nanoseconds, so
/// that `63.794000000000004` prints as `63.794` (as `info` and the
/// summaries print log times).
pub fn seconds(t: f64) -> f64 {
    if t.is_finite() && t >= 0.0 {
        time_to_nanos(t) as f64 / 1e9
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classify_inverts_the_topic_builders() {
        for s in Stage::ALL {
            assert_eq!(classify(&s.state_topic()), (Some(s), TopicKind::State));
            assert_eq!(classify(&s.bed_topic()), (Some(s), TopicKind::Bed));
            assert_eq!(classify(&s.pickup_topic()), (Some(s), TopicKind::Pickup));
            assert_eq!(
                classify(&s.collision_topic()),
                (Some(s), TopicKind::Collision)
            );
            assert_eq!(
                classify(&s.scene_particles_topic()),
                (Some(s), TopicKind::Scene)
            );
            assert_eq!(classify(&s.scene_bed_topic()), (Some(s), TopicKind::Scene));
            assert_eq!(Stage::from_metadata_name(&s.metadata_name()), Some(s));
        }
        assert_eq!(
            classify(TOPIC_MPT_FLOW),
            (Some(Stage::Mpt), TopicKind::Flow)
        );
        assert_eq!(classify("/spt/other"), (Some(Stage::Spt), TopicKind::Other));
        assert_eq!(classify("/xyz/state"), (None, TopicKind::Other));
        assert_eq!(classify("state"), (None, TopicKind::Other));
        assert_eq!(Stage::from_metadata_name("bedload.run"), None);
    }
}

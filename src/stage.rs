//! The two stages of a run (MODEL.md §8): one name shared by the physics
//! (the run sequence), the log (topic and metadata names, `log::topics`) and
//! the analyser. Nothing else lives here.

/// The two stages of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stage {
    /// Single-particle tracing.
    Spt,
    /// Multiple-particle tracing.
    Mpt,
}

impl Stage {
    /// Both stages, in the order they run.
    pub const ALL: [Stage; 2] = [Stage::Spt, Stage::Mpt];

    /// `spt` or `mpt`.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Spt => "spt",
            Stage::Mpt => "mpt",
        }
    }

    /// The stage of a name (`spt`, `mpt`).
    pub fn from_name(s: &str) -> Option<Stage> {
        match s {
            "spt" => Some(Stage::Spt),
            "mpt" => Some(Stage::Mpt),
            _ => None,
        }
    }
}

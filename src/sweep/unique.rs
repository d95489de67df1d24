//! Plans with duplicate entries are refused: one seed twice, or two
//! entries that resolve to the same run (the same config, seed included,
//! however their cases spell it). Two such entries would share one log
//! or record one run twice, and a pooled analysis would count it twice.

use super::{Entry, Plan};

/// A seed listed twice: `seeds[j] = S` repeats `seeds[i]`.
pub(super) fn seeds_once(plan: &Plan) -> Result<(), String> {
    for (j, s) in plan.seeds.iter().enumerate() {
        if let Some(i) = plan.seeds[..j].iter().position(|o| o == s) {
            return Err(format!(
                "seeds[{j}] = {s} repeats seeds[{i}]: each case runs once per seed, so every seed must differ"
            ));
        }
    }
    Ok(())
}

/// Two grid entries of one resolved config (the same run twice), naming both.
pub(super) fn entries_once(entries: &[Entry]) -> Result<(), String> {
    for (j, b) in entries.iter().enumerate() {
        if let Some(a) = entries[..j].iter().find(|a| a.config == b.config) {
            return Err(format!(
                "entry {} (case {:?} seed {}) and entry {} (case {:?} seed {}) are the same run: their overrides [{}] and [{}] resolve to one config; remove one of the two",
                a.index,
                a.case,
                a.seed,
                b.index,
                b.case,
                b.seed,
                a.overrides_field(),
                b.overrides_field()
            ));
        }
    }
    Ok(())
}

//! Periodic boundary in `x` (MODEL.md §6, paper Fig. 6).
//!
//! The minimum-image distance gives exactly the interactions of the paper's
//! duplicated-particle regions.

/// Minimum-image streamwise separation `dx` in a periodic domain of length `l`.
#[inline]
pub fn minimum_image(dx: f64, l: f64) -> f64 {
    // Well inside half a period (with room for the division's rounding)
    // `(dx / l).round()` is ±0 and the result is `dx`, or +0 for dx = −0
    // (`+ 0.0`): the same bits without the rounding call.
    if dx.abs() < 0.4375 * l {
        dx + 0.0
    } else {
        dx - l * (dx / l).round()
    }
}

/// Wrap `x` into `[0, l)`: a grain leaving through `x = l` re-enters at `x − l`.
#[inline]
pub fn wrap(x: f64, l: f64) -> f64 {
    let w = x.rem_euclid(l);
    // rem_euclid can round up to exactly l for tiny negative x
    if w >= l {
        0.0
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_image_picks_the_nearest_copy() {
        let l = 0.188;
        assert!((minimum_image(0.18, l) - (0.18 - 0.188)).abs() < 1e-15);
        assert!((minimum_image(-0.18, l) - (0.188 - 0.18)).abs() < 1e-15);
        assert_eq!(minimum_image(0.05, l), 0.05);
        assert!((minimum_image(0.188 * 3.0 + 0.01, l) - 0.01).abs() < 1e-12);
    }

    #[test]
    fn wrap_into_domain() {
        let l = 0.188;
        assert!((wrap(0.19, l) - 0.002).abs() < 1e-15);
        assert!((wrap(-0.002, l) - 0.186).abs() < 1e-15);
        assert_eq!(wrap(0.0, l), 0.0);
        assert_eq!(wrap(-1e-300, l), 0.0);
        assert!(wrap(l, l) < l);
    }
}

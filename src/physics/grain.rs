//! A grain's class and the bed it moves over (MODEL.md §1, §3).
//!
//! Everything that follows from a grain's diameter lives in its
//! [`GrainClass`]: its volume, the coefficients of Eqs. 1–3 (`K`, `24ν/d`,
//! and the weight and slope terms divided by the virtual mass), the drag's
//! `C_D∞` and the energy threshold of Eq. 6. A run holds its classes in a
//! [`ClassTable`] and every grain carries the index of its own
//! ([`Grain::class`](super::system::Grain::class)). The bed is a [`Bed`] of
//! spheres with centres and diameters; the contact distance of two spheres
//! and the contact envelope over a bed sphere come from the two diameters.
//!
//! Today every run has one class and a bed of equal touching spheres of the
//! same diameter (§1), so every distance below reduces to `d` exactly.

use crate::formulas::A3;

/// Kinematic state of one grain: centre `(x, y)` in m, velocity `(u, v)` in m/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Kinematics {
    /// Streamwise centre, m (not wrapped during a step).
    pub x: f64,
    /// Centre height above the bed-sphere centres, m.
    pub y: f64,
    /// Streamwise velocity, m/s.
    pub u: f64,
    /// Upward velocity, m/s.
    pub v: f64,
}

impl Kinematics {
    /// Linear interpolation between `self` (at 0) and `end` (at 1).
    #[inline]
    pub fn lerp(&self, end: &Kinematics, w: f64) -> Kinematics {
        Kinematics {
            x: self.x + w * (end.x - self.x),
            y: self.y + w * (end.y - self.y),
            u: self.u + w * (end.u - self.u),
            v: self.v + w * (end.v - self.v),
        }
    }

    /// `self + h·k`, component by component (a Runge–Kutta stage).
    #[inline]
    pub(crate) fn add_scaled(&self, k: &Kinematics, h: f64) -> Kinematics {
        Kinematics {
            x: self.x + h * k.x,
            y: self.y + h * k.y,
            u: self.u + h * k.u,
            v: self.v + h * k.v,
        }
    }

    /// All four components are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.u.is_finite() && self.v.is_finite()
    }
}

/// The coefficients of Eqs. 1–2 divided by the virtual mass `s + C_M`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionCoefficients {
    /// `K = (3/4) / ((s + C_M)·d)`, 1/m.
    pub drag_factor: f64,
    /// `G_x = (s − 1)·g·sin θ / (s + C_M)`, m/s².
    pub gravity_x: f64,
    /// `G_y = (s − 1)·g·cos θ / (s + C_M)`, m/s².
    pub gravity_y: f64,
    /// `24·ν/d`, m/s: the viscous part of `C_D·|w|` (Eq. 3).
    pub viscous_drag: f64,
}

impl MotionCoefficients {
    /// From the diameter `d`, specific density `s`, added-mass coefficient
    /// `C_M`, gravity `g`, `sin θ` of the slope and the kinematic viscosity
    /// `ν` (MODEL.md §3).
    pub fn new(d: f64, s: f64, c_m: f64, g: f64, sin_slope: f64, nu: f64) -> Self {
        let virtual_mass = s + c_m;
        let cos_slope = (1.0 - sin_slope * sin_slope).sqrt();
        // Eqs. 1–3: K, G_x, G_y
        MotionCoefficients {
            drag_factor: 0.75 / (virtual_mass * d),
            gravity_x: (s - 1.0) * g * sin_slope / virtual_mass,
            gravity_y: (s - 1.0) * g * cos_slope / virtual_mass,
            // Eq. 3: C_D·|w| = C_D∞·|w| + 24·ν/d (evaluated as before: (24·ν)/d)
            viscous_drag: 24.0 * nu / d,
        }
    }
}

/// One size class of grain: its diameter and what follows from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrainClass {
    /// Diameter `d`, m.
    pub diameter: f64,
    /// Volume `A3·d³`, m³.
    pub volume: f64,
    /// `C_D∞` of Eq. 3.
    pub drag_coefficient_inf: f64,
    /// `K`, `G_x`, `G_y` and `24ν/d` of Eqs. 1–3.
    pub motion: MotionCoefficients,
    /// Virtual mass over the fluid's density per unit volume, `s + C_M`.
    pub virtual_mass: f64,
    /// The right side of Eq. 6 per unit volume over `ρ`, `(s − 1)·g·Δ_b`,
    /// m²/s²: a rebound whose `(s + C_M)·v_out²/2` does not exceed it stops.
    pub stop_energy: f64,
    /// `K·C_L` of §17a's lift, 1/m, with `K` the drag's factor; `None` when
    /// the lift is off (the force law then has no lift term at all).
    pub lift_factor: Option<f64>,
}

/// The grain properties a class is built from (besides its diameter).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrainMaterial {
    /// Specific density `s = σ/ρ`.
    pub density_ratio: f64,
    /// Added-mass coefficient `C_M`.
    pub added_mass: f64,
    /// `C_D∞` of Eq. 3.
    pub drag_coefficient_inf: f64,
    /// Kinematic viscosity `ν`, m²/s.
    pub kinematic_viscosity: f64,
    /// Gravitational acceleration `g`, m/s².
    pub gravity: f64,
    /// `sin θ` of the bed slope.
    pub sin_slope: f64,
    /// Protrusion height `Δ_b` over the diameter (Eq. 6).
    pub protrusion_per_d: f64,
    /// Lift coefficient `C_L` of §17a, `None` without lift.
    pub lift_coefficient: Option<f64>,
}

impl GrainClass {
    /// The class of diameter `d` (m) of grains of `material`.
    pub fn new(d: f64, m: &GrainMaterial) -> GrainClass {
        let motion = MotionCoefficients::new(
            d,
            m.density_ratio,
            m.added_mass,
            m.gravity,
            m.sin_slope,
            m.kinematic_viscosity,
        );
        GrainClass {
            diameter: d,
            volume: A3 * d * d * d,
            drag_coefficient_inf: m.drag_coefficient_inf,
            // MODEL §17a: K·C_L, the same K as the drag's
            lift_factor: m.lift_coefficient.map(|c_l| motion.drag_factor * c_l),
            motion,
            virtual_mass: m.density_ratio + m.added_mass,
            // Eq. 6, right side: (s − 1)·g·Δ_b
            stop_energy: (m.density_ratio - 1.0) * m.gravity * (m.protrusion_per_d * d),
        }
    }

    /// Protrusion height `Δ_b` of Eq. 6, m (as `stop_energy` holds it).
    pub fn protrusion(&self, density_ratio: f64, gravity: f64) -> f64 {
        self.stop_energy / ((density_ratio - 1.0) * gravity)
    }
}

/// The classes of a run, indexed by [`Grain::class`](super::system::Grain::class).
#[derive(Debug, Clone, PartialEq)]
pub struct ClassTable {
    classes: Vec<GrainClass>,
    /// The largest diameter, m (the broad phase's reach).
    largest: f64,
}

impl ClassTable {
    /// A table of the given classes (at least one).
    ///
    /// # Panics
    /// With no class: a run always has one (the config builds it).
    pub fn new(classes: Vec<GrainClass>) -> ClassTable {
        assert!(!classes.is_empty(), "a class table needs a class");
        let largest = classes.iter().map(|c| c.diameter).fold(0.0, f64::max);
        ClassTable { classes, largest }
    }

    /// The table of one class.
    pub fn single(class: GrainClass) -> ClassTable {
        ClassTable::new(vec![class])
    }

    /// Class `i`.
    #[inline(always)]
    pub fn get(&self, i: u8) -> &GrainClass {
        &self.classes[usize::from(i)]
    }

    /// The class the single-grain stage and the run's sizing use (MODEL.md
    /// §8): the first (with one class, the only one).
    #[inline]
    pub fn reference(&self) -> &GrainClass {
        &self.classes[0]
    }

    /// Mutable access to every class (tests switch terms off through it).
    pub fn iter_mut(&mut self) -> impl Iterator<Item = &mut GrainClass> {
        self.classes.iter_mut()
    }

    /// Every class in index order.
    pub fn iter(&self) -> impl Iterator<Item = &GrainClass> {
        self.classes.iter()
    }

    /// Number of classes.
    pub fn len(&self) -> usize {
        self.classes.len()
    }

    /// Never true (a table has a class); for symmetry with `len`.
    pub fn is_empty(&self) -> bool {
        self.classes.is_empty()
    }

    /// The largest diameter of the table, m.
    #[inline]
    pub fn largest_diameter(&self) -> f64 {
        self.largest
    }
}

/// Centre distance at which spheres of diameters `a` and `b` touch,
/// `(a + b)/2` (MODEL.md §1, §5; `d` exactly when `a = b = d`).
#[inline(always)]
pub fn contact_distance(a: f64, b: f64) -> f64 {
    0.5 * (a + b)
}

/// One sphere of the bed: its centre `x` (at height 0) and diameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BedSphere {
    /// Centre, m (unwrapped: on the periodic line of the grain asking).
    pub x: f64,
    /// Diameter, m.
    pub diameter: f64,
}

/// The bed (MODEL.md §1): one row of touching spheres, centres at height 0.
/// Today the spheres are equal, of diameter `d`, centred at `x_k = k·d`;
/// the centres are computed, not stored, so that any `x` on the unwrapped
/// line has its sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bed {
    diameter: f64,
}

impl Bed {
    /// A bed of equal touching spheres of diameter `d`, m.
    pub fn uniform(d: f64) -> Bed {
        Bed { diameter: d }
    }

    /// The bed spheres' diameter, m (the highest crest is at half of it).
    #[inline(always)]
    pub fn sphere_diameter(&self) -> f64 {
        self.diameter
    }

    /// The bed sphere whose centre is nearest to `x` (centres at `k·d`).
    #[inline]
    pub fn nearest_sphere(&self, x: f64) -> BedSphere {
        let d = self.diameter;
        BedSphere {
            x: (x / d).round() * d,
            diameter: d,
        }
    }

    /// Every bed sphere whose centre lies within `reach` of `[lo, hi]`, in
    /// ascending `x`.
    #[inline]
    pub fn spheres_near(&self, lo: f64, hi: f64, reach: f64) -> impl Iterator<Item = BedSphere> {
        let d = self.diameter;
        let k_lo = ((lo - reach) / d).floor() as i64;
        let k_hi = ((hi + reach) / d).ceil() as i64;
        (k_lo..=k_hi).map(move |k| BedSphere {
            x: k as f64 * d,
            diameter: d,
        })
    }

    /// Contact envelope `y_c(x) = sqrt(r² − (x − x_k)²)` for a grain of
    /// diameter `grain_d` over the nearest bed sphere, `r` the contact
    /// distance of the two: the lowest centre height without overlap
    /// (MODEL.md §1).
    #[inline]
    pub fn envelope(&self, x: f64, grain_d: f64) -> f64 {
        let k = self.nearest_sphere(x);
        let r = contact_distance(grain_d, k.diameter);
        let dx = x - k.x;
        (r * r - dx * dx).max(0.0).sqrt()
    }

    /// The crest level of the bed, m: the top of its highest sphere.
    #[inline]
    pub fn crest(&self) -> f64 {
        0.5 * self.diameter
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    const D: f64 = 0.005;

    /// Natural sand in water, no slope, no lift (the unit tests' material).
    pub(crate) fn material() -> GrainMaterial {
        GrainMaterial {
            density_ratio: 2.65,
            added_mass: 0.5,
            drag_coefficient_inf: 0.4,
            kinematic_viscosity: 1e-6,
            gravity: 9.81,
            sin_slope: 0.0,
            protrusion_per_d: 0.2,
            lift_coefficient: None,
        }
    }

    #[test]
    fn a_class_holds_what_follows_from_its_diameter() {
        let c = GrainClass::new(D, &material());
        assert_eq!(c.volume, std::f64::consts::PI / 6.0 * D * D * D);
        // K = 3/4 / ((s + C_M) d) = 0.75 / (3.15 · 0.005)
        assert!((c.motion.drag_factor - 47.619_047_619_047_6).abs() < 1e-10);
        assert_eq!(c.virtual_mass, 3.15);
        // (s − 1) g Δ_b = 1.65 · 9.81 · 0.001 = 0.0161865
        assert!((c.stop_energy - 0.016_186_5).abs() < 1e-15);
        assert!((c.protrusion(2.65, 9.81) - 0.001).abs() < 1e-15);
    }

    #[test]
    fn equal_spheres_touch_at_one_diameter_exactly() {
        for d in [1e-4, 0.002, D, 0.008, 0.1] {
            assert_eq!(contact_distance(d, d), d);
        }
        assert_eq!(contact_distance(0.002, 0.008), 0.005);
    }

    #[test]
    fn the_envelope_is_a_circle_of_one_diameter_over_each_sphere() {
        let bed = Bed::uniform(D);
        assert_eq!(bed.envelope(0.0, D), D);
        assert_eq!(bed.envelope(3.0 * D, D), D);
        // half way between two centres: sqrt(d² − (d/2)²) = d·√3/2
        assert!((bed.envelope(0.5 * D, D) - D * 0.75f64.sqrt()).abs() < 1e-15);
        // a smaller grain sits lower: r = (0.002 + 0.005)/2 over the centre
        assert!((bed.envelope(0.0, 0.002) - 0.0035).abs() < 1e-15);
        let near: Vec<f64> = bed.spheres_near(0.0, D, D).map(|s| s.x).collect();
        assert_eq!(near, vec![-D, 0.0, D, 2.0 * D]);
        assert_eq!(bed.crest(), 0.5 * D);
    }

    #[test]
    fn a_table_knows_its_largest_class() {
        let m = material();
        let t = ClassTable::new(vec![GrainClass::new(0.002, &m), GrainClass::new(0.008, &m)]);
        assert_eq!(t.largest_diameter(), 0.008);
        assert_eq!(t.get(1).diameter, 0.008);
        assert_eq!(t.reference().diameter, 0.002);
        assert_eq!(t.len(), 2);
    }
}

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
/// A uniform bed has equal spheres of diameter `d` centred at `x_k = k·d`,
/// computed, not stored, so that any `x` on the unwrapped line has its
/// sphere; a graded bed (MODEL.md §18a) holds its [`BedRow`].
#[derive(Debug, Clone, PartialEq)]
pub struct Bed {
    /// The spheres' diameter (graded: the largest), m.
    diameter: f64,
    /// The crest level below which no grain's centre can be, m (uniform:
    /// `d/2`; graded: half the smallest sphere's diameter).
    crest: f64,
    /// The row of a graded bed; `None` for a uniform one.
    row: Option<std::sync::Arc<BedRow>>,
}

/// The most classes of a run (MODEL.md §18a; `sediment.classes`).
pub const MAX_CLASSES: usize = 16;

/// What a graded bed's contacts counted (MODEL.md §18b), per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GradedCounts {
    /// Stochastic rebounds on a hidden arc (`rebound_hidden_arc`).
    pub rebound_hidden_arc: u64,
    /// Bed contacts made from inside the envelope, per class
    /// (`contacts_inside_envelope`).
    pub contacts_inside_envelope: [u64; MAX_CLASSES],
    /// Pairs of grains overlapping at the end of a step, summed over the
    /// steps (`overlap_pairs`).
    pub overlap_pairs: u64,
}

impl Bed {
    /// A bed of equal touching spheres of diameter `d`, m.
    pub fn uniform(d: f64) -> Bed {
        Bed {
            diameter: d,
            crest: 0.5 * d,
            row: None,
        }
    }

    /// The bed of a graded sediment's row (MODEL.md §18a).
    pub fn graded(row: BedRow) -> Bed {
        Bed {
            diameter: row.largest_sphere_diameter(),
            crest: 0.5 * row.smallest_diameter(),
            row: Some(std::sync::Arc::new(row)),
        }
    }

    /// The row of a graded bed, `None` for a uniform one.
    #[inline(always)]
    pub fn row(&self) -> Option<&BedRow> {
        self.row.as_deref()
    }

    /// The bed spheres' diameter (graded: the largest), m (the highest
    /// crest is at half of it).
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

    /// The crest level of the bed, m: the top of its highest sphere (graded:
    /// of its lowest, below which no grain's centre can be).
    #[inline]
    pub fn crest(&self) -> f64 {
        self.crest
    }
}

/// Mixed into the run's seed for the bed row's generator (MODEL.md §18a),
/// so that its stream is neither the run's main one nor §13's ("bedorder"
/// in ASCII).
pub const BED_SEED_SALT: u64 = 0x6265_646f_7264_6572;

/// Sand is finer than this, m: a class at 2 mm is gravel (MODEL.md §18a).
pub const SAND_LIMIT: f64 = 0.002;

/// The number of bed spheres of each class for a row of target length
/// `target_length` (MODEL.md §18a): `n_i = round(F_i·L_t/d_i)`, halves
/// rounded up, at least 1.
pub fn class_counts(diameters: &[f64], fractions: &[f64], target_length: f64) -> Vec<u32> {
    diameters
        .iter()
        .zip(fractions)
        .map(|(d, f)| ((f * target_length / d + 0.5).floor() as u32).max(1))
        .collect()
}

/// A uniform random order of the class labels of a row with `counts[i]`
/// spheres of class `i` (MODEL.md §18a): the labels in class order, then a
/// Fisher–Yates shuffle from the last place down, place `p` swapped with
/// `⌊u·(p + 1)⌋` for one uniform `u` of `rng` each.
pub fn shuffled_order(counts: &[u32], rng: &mut impl rand::Rng) -> Vec<u8> {
    use rand::RngExt;
    let mut order: Vec<u8> = counts
        .iter()
        .enumerate()
        .flat_map(|(i, &n)| std::iter::repeat_n(i as u8, n as usize))
        .collect();
    for p in (1..order.len()).rev() {
        let u: f64 = rng.random();
        let q = ((u * (p + 1) as f64) as usize).min(p);
        order.swap(p, q);
    }
    order
}

/// A graded sediment of more than one class (MODEL.md §18): the classes,
/// their bed fractions, the hiding option and the bed's generator seed.
/// (One class is no graded sediment: the run is §§1–17's.)
#[derive(Debug, Clone, PartialEq)]
pub struct GradedSediment {
    /// The classes in increasing diameter.
    pub classes: ClassTable,
    /// The nominal bed fractions `F_i`, normalised.
    pub fractions: Vec<f64>,
    /// Egiazaroff's hiding (`sediment.hiding = "egiazaroff"`) or none.
    pub hiding: bool,
    /// The run's seed, from which the bed's generator is derived.
    pub seed: u64,
}

impl GradedSediment {
    /// The class diameters `d_i`, m.
    pub fn diameters(&self) -> Vec<f64> {
        self.classes.iter().map(|c| c.diameter).collect()
    }

    /// The bed row for the target length `target_length` (the sizing's
    /// `L`): `n_i = round(F_i·L_t/d_i)` spheres of each class in the order
    /// the bed's generator draws (MODEL.md §18a).
    pub fn bed_row(&self, target_length: f64) -> BedRow {
        let d = self.diameters();
        let counts = class_counts(&d, &self.fractions, target_length);
        BedRow::drawn(&d, &counts, self.seed)
    }
}

/// A sum of floats kept exactly as non-overlapping partials (Shewchuk
/// 1997), its value the exactly rounded sum (as Python's `math.fsum`).
#[derive(Debug, Clone, Default)]
struct ExactSum {
    partials: Vec<f64>,
}

impl ExactSum {
    fn add(&mut self, mut x: f64) {
        let mut i = 0;
        for j in 0..self.partials.len() {
            let mut y = self.partials[j];
            if x.abs() < y.abs() {
                std::mem::swap(&mut x, &mut y);
            }
            let hi = x + y;
            let lo = y - (hi - x);
            if lo != 0.0 {
                self.partials[i] = lo;
                i += 1;
            }
            x = hi;
        }
        self.partials.truncate(i);
        self.partials.push(x);
    }

    fn value(&self) -> f64 {
        let p = &self.partials;
        let Some(&last) = p.last() else {
            return 0.0;
        };
        let mut n = p.len() - 1;
        let (mut hi, mut lo) = (last, 0.0);
        while n > 0 {
            let x = hi;
            let y = p[n - 1];
            n -= 1;
            hi = x + y;
            lo = y - (hi - x);
            if lo != 0.0 {
                break;
            }
        }
        // round half-even correctly when the rest has the sign of lo
        if n > 0 && ((lo < 0.0 && p[n - 1] < 0.0) || (lo > 0.0 && p[n - 1] > 0.0)) {
            let y = lo * 2.0;
            let x = hi + y;
            if y == x - hi {
                hi = x;
            }
        }
        hi
    }
}

/// One place of a class's contact envelope: its height and the sphere
/// that owns it (MODEL.md §18a).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvelopePoint {
    /// `y_c,j(x)`, m.
    pub height: f64,
    /// Index `k` of the owning sphere in the row, `0 ≤ k < n_b`.
    pub owner: usize,
    /// The owner's centre, on the periodic line of the `x` asked (m).
    pub owner_x: f64,
    /// `R_jk`, the contact distance of the grain and the owner, m.
    pub reach: f64,
}

/// The bed row of a graded sediment (MODEL.md §18a): touching spheres of
/// several classes, the first centred at `x = 0`, periodic over the sum of
/// their diameters.
#[derive(Debug, Clone, PartialEq)]
pub struct BedRow {
    /// Class of each sphere, in row order.
    order: Vec<u8>,
    /// Centre `x_k` of each sphere, m.
    centres: Vec<f64>,
    /// Diameter `d_(k)` of each sphere, m.
    diameters: Vec<f64>,
    /// The class diameters `d_i`, m.
    class_diameters: Vec<f64>,
    /// `L = Σ_k d_(k)`, m.
    length: f64,
    /// The largest sphere's diameter, m.
    largest_sphere: f64,
    /// The largest class diameter, m.
    largest_class: f64,
    /// The row indices of each class's spheres, ascending (the ray
    /// construction's nearest sphere of a class).
    members: Vec<Vec<u32>>,
    /// For each of `n_b` buckets of width `L/n_b`, the last sphere whose
    /// centre is at or before the bucket's start (0 if none): where the
    /// search for the sphere at an `x` starts.
    buckets: Vec<u32>,
}

impl BedRow {
    /// The row of the given class order over classes of `class_diameters`:
    /// `x_0 = 0`, `x_(k+1) = x_k + (d_(k) + d_(k+1))/2`, `L = Σ_k d_(k)`.
    ///
    /// # Panics
    /// With an empty order or a class label without a diameter (the plan
    /// builds the order from the counts).
    pub fn from_order(class_diameters: &[f64], order: Vec<u8>) -> BedRow {
        assert!(!order.is_empty(), "a bed row needs a sphere");
        let diameters: Vec<f64> = order
            .iter()
            .map(|&i| class_diameters[usize::from(i)])
            .collect();
        // exactly rounded sums, so that x_k and L do not depend on the
        // order of additions (one class: x_k = k·d to the bit)
        let mut centres = Vec::with_capacity(order.len());
        let mut sum = ExactSum::default();
        for (k, &d) in diameters.iter().enumerate() {
            if k > 0 {
                sum.add(contact_distance(diameters[k - 1], d));
            }
            centres.push(sum.value());
        }
        let mut total = ExactSum::default();
        for &d in &diameters {
            total.add(d);
        }
        let length = total.value();
        let largest = |d: &[f64]| d.iter().fold(0.0f64, |a, &b| a.max(b));
        let mut members = vec![Vec::new(); class_diameters.len()];
        for (k, &i) in order.iter().enumerate() {
            members[usize::from(i)].push(k as u32);
        }
        let n_b = order.len();
        let buckets = (0..n_b)
            .map(|b| {
                let start = b as f64 * (length / n_b as f64);
                centres.partition_point(|&c| c <= start).saturating_sub(1) as u32
            })
            .collect();
        BedRow {
            members,
            buckets,
            order,
            centres,
            largest_sphere: largest(&diameters),
            largest_class: largest(class_diameters),
            diameters,
            class_diameters: class_diameters.to_vec(),
            length,
        }
    }

    /// The row of `counts[i]` spheres of each class in an order drawn from
    /// the bed's own generator, seeded from the run's seed (MODEL.md §18a).
    pub fn drawn(class_diameters: &[f64], counts: &[u32], run_seed: u64) -> BedRow {
        use rand::SeedableRng;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(run_seed ^ BED_SEED_SALT);
        BedRow::from_order(class_diameters, shuffled_order(counts, &mut rng))
    }

    /// The class of each sphere, in row order (the log records it).
    pub fn order(&self) -> &[u8] {
        &self.order
    }

    /// The centres `x_k`, m.
    pub fn centres(&self) -> &[f64] {
        &self.centres
    }

    /// The largest sphere's diameter, m.
    #[inline]
    pub fn largest_sphere_diameter(&self) -> f64 {
        self.largest_sphere
    }

    /// The spheres' diameters `d_(k)`, m.
    pub fn sphere_diameters(&self) -> &[f64] {
        &self.diameters
    }

    /// The smallest sphere's diameter, m.
    pub fn smallest_diameter(&self) -> f64 {
        self.diameters.iter().fold(f64::INFINITY, |a, &b| a.min(b))
    }

    /// Number of spheres `n_b`.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    /// Never true (a row has a sphere); for symmetry with `len`.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// The periodic length `L`, m.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// The number of spheres of each class `n_i`.
    pub fn class_counts(&self) -> Vec<u32> {
        let mut n = vec![0u32; self.class_diameters.len()];
        for &i in &self.order {
            n[usize::from(i)] += 1;
        }
        n
    }

    /// The realised fractions `F_i' = n_i·d_i/L`.
    pub fn realised_fractions(&self) -> Vec<f64> {
        self.class_counts()
            .iter()
            .zip(&self.class_diameters)
            .map(|(&n, d)| f64::from(n) * d / self.length)
            .collect()
    }

    /// The realised mean size `d_m' = Σ F_i'·d_i`, m.
    pub fn realised_mean_diameter(&self) -> f64 {
        self.realised_fractions()
            .iter()
            .zip(&self.class_diameters)
            .map(|(f, d)| f * d)
            .sum()
    }

    /// The realised geometric mean size `d_g' = exp(Σ F_i'·ln d_i)`, m.
    pub fn realised_geometric_mean_diameter(&self) -> f64 {
        self.realised_fractions()
            .iter()
            .zip(&self.class_diameters)
            .map(|(f, d)| f * d.ln())
            .sum::<f64>()
            .exp()
    }

    /// The realised sand fraction `F_s' = Σ F_i'` over the classes finer
    /// than 2 mm.
    pub fn realised_sand_fraction(&self) -> f64 {
        self.realised_fractions()
            .iter()
            .zip(&self.class_diameters)
            .filter(|(_, &d)| d < SAND_LIMIT)
            // from +0.0: an empty f64 sum is −0.0, which a log would print
            .fold(0.0, |acc, (f, _)| acc + f)
    }

    /// Sphere `j` of the unwrapped row (any integer: `j mod n_b`, shifted by
    /// whole periods): its index in the row and its centre.
    #[inline]
    pub fn unwrapped(&self, j: i64) -> (usize, f64) {
        let n = self.order.len() as i64;
        let (period, k) = (j.div_euclid(n), j.rem_euclid(n) as usize);
        (k, self.centres[k] + period as f64 * self.length)
    }

    /// The unwrapped index of the sphere of class `class` nearest to the
    /// unwrapped index `j` on one side: the first at or after `j`
    /// (`forward`) or the last at or before it; `None` for a class without
    /// a sphere in the row.
    #[inline]
    pub fn next_of_class(&self, class: usize, j: i64, forward: bool) -> Option<i64> {
        let members = self.members.get(class)?;
        let (&first, &last) = (members.first()?, members.last()?);
        let n = self.order.len() as i64;
        let (period, k) = (j.div_euclid(n), j.rem_euclid(n) as u32);
        Some(if forward {
            let at = members.partition_point(|&m| m < k);
            match members.get(at) {
                Some(&m) => period * n + i64::from(m),
                None => (period + 1) * n + i64::from(first),
            }
        } else {
            match members.partition_point(|&m| m <= k) {
                0 => (period - 1) * n + i64::from(last),
                at => period * n + i64::from(members[at - 1]),
            }
        })
    }

    /// The number of classes the row's labels index.
    pub fn class_count(&self) -> usize {
        self.members.len()
    }

    /// The unwrapped index of a sphere whose centre is within one largest
    /// diameter of `x` (the start of the scans below).
    #[inline]
    pub fn index_near(&self, x: f64) -> i64 {
        let period = (x / self.length).floor();
        let xw = x - period * self.length;
        // the last centre at or before `xw` (0 if none), from its bucket
        let n = self.order.len();
        let bucket = ((xw / (self.length / n as f64)) as usize).min(n - 1);
        let mut k = self.buckets[bucket] as usize;
        while k > 0 && self.centres[k] > xw {
            k -= 1;
        }
        while k + 1 < n && self.centres[k + 1] <= xw {
            k += 1;
        }
        period as i64 * n as i64 + k as i64
    }

    /// Every sphere of the unwrapped row whose centre lies in `(lo, hi)`, as
    /// (row index, centre), in ascending `x`.
    pub fn spheres_between(&self, lo: f64, hi: f64) -> impl Iterator<Item = (usize, f64)> + '_ {
        let mut j = self.index_near(lo);
        while self.unwrapped(j).1 > lo {
            j -= 1;
        }
        (j..)
            .map(|j| self.unwrapped(j))
            .skip_while(move |&(_, x)| x <= lo)
            .take_while(move |&(_, x)| x < hi)
    }

    /// The contact envelope of a grain of diameter `grain_d` at `x` (any
    /// `x`: periodic images included) and its owner (MODEL.md §18a):
    /// `y_c,j(x) = max_k sqrt(R_jk² − (x − x_k)²)` over the spheres with
    /// `|x − x_k| < R_jk`, the owner the sphere of the largest
    /// `R_jk² − (x − x_k)²`, ties to the lower `k`.
    pub fn envelope(&self, x: f64, grain_d: f64) -> EnvelopePoint {
        let reach = contact_distance(grain_d, self.largest_class);
        let mut best: Option<(f64, EnvelopePoint)> = None;
        for (k, xk) in self.spheres_between(x - reach, x + reach) {
            let r = contact_distance(grain_d, self.diameters[k]);
            let dx = x - xk;
            if dx.abs() >= r {
                continue;
            }
            let q = r * r - dx * dx;
            let better = match &best {
                None => true,
                Some((bq, b)) => q > *bq || (q == *bq && k < b.owner),
            };
            if better {
                best = Some((
                    q,
                    EnvelopePoint {
                        height: q.sqrt(),
                        owner: k,
                        owner_x: xk,
                        reach: r,
                    },
                ));
            }
        }
        // the spheres touch and every R_jk exceeds d_(k)/2: every x has one
        best.map(|(_, p)| p)
            .expect("a row of touching spheres covers every x")
    }

    /// The centre height of an entrainment candidate of diameter `grain_d`
    /// at `x`: the crest height `R_ik` of the owner of `x` (MODEL.md §18c;
    /// never below the envelope).
    pub fn candidate_height(&self, x: f64, grain_d: f64) -> f64 {
        self.envelope(x, grain_d).reach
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

    /// MODEL.md §18's reference values (`tests/data/graded.json`, a copy of
    /// `shared/vectors/graded.json`).
    pub(crate) fn graded() -> serde_json::Value {
        serde_json::from_str(include_str!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/graded.json"
        )))
        .expect("graded.json")
    }

    pub(crate) fn num(v: &serde_json::Value, k: &str) -> f64 {
        v[k].as_f64()
            .unwrap_or_else(|| panic!("no number {k} in {v}"))
    }

    pub(crate) fn nums(v: &serde_json::Value, k: &str) -> Vec<f64> {
        v[k].as_array()
            .unwrap_or_else(|| panic!("no array {k}"))
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    }

    pub(crate) fn close(a: f64, b: f64, tol: f64, what: &str) {
        assert!((a - b).abs() <= tol, "{what}: got {a}, expected {b}");
    }

    /// The named bed of `graded.json`'s `bed_row` section, and its record.
    pub(crate) fn graded_bed(name: &str) -> (BedRow, serde_json::Value) {
        let v = graded();
        let rec = v["bed_row"]["beds"]
            .as_array()
            .unwrap()
            .iter()
            .find(|b| b["name"] == name)
            .unwrap_or_else(|| panic!("no bed {name}"))
            .clone();
        let order: Vec<u8> = rec["order"]
            .as_array()
            .unwrap()
            .iter()
            .map(|i| i.as_u64().unwrap() as u8)
            .collect();
        (
            BedRow::from_order(&nums(&rec, "class_diameters"), order),
            rec,
        )
    }

    #[test]
    fn graded_bed_rows_match_the_vectors() {
        let v = graded();
        for rec in v["bed_row"]["beds"].as_array().unwrap() {
            let name = rec["name"].as_str().unwrap();
            let (row, _) = graded_bed(name);
            assert_eq!(row.len() as u64, rec["n_b"].as_u64().unwrap(), "{name}");
            let x = nums(rec, "x_k");
            assert_eq!(row.centres()[0], 0.0, "{name}: a centre at x = 0");
            // exactly rounded sums: the vectors' values to the bit
            assert_eq!(row.centres(), &x[..], "{name}");
            assert_eq!(row.length(), num(rec, "L"), "{name}");
            let n: Vec<u64> = rec["n_i"]
                .as_array()
                .unwrap()
                .iter()
                .map(|n| n.as_u64().unwrap())
                .collect();
            let have: Vec<u64> = row.class_counts().iter().map(|&n| u64::from(n)).collect();
            assert_eq!(have, n, "{name}");
            for (a, b) in row.realised_fractions().iter().zip(nums(rec, "F_realised")) {
                close(*a, b, 1e-12, &format!("{name} F_i'"));
            }
            close(
                row.realised_mean_diameter(),
                num(rec, "d_m_realised"),
                1e-15,
                name,
            );
            close(
                row.realised_geometric_mean_diameter(),
                num(rec, "d_g_realised"),
                1e-15,
                name,
            );
            close(
                row.realised_sand_fraction(),
                num(rec, "F_s_realised"),
                1e-12,
                name,
            );
            // a bed without sand has +0 of it, not the empty sum's −0
            assert!(row.realised_sand_fraction().is_sign_positive(), "{name}");
            // periodic: the last sphere touches the first across x = L
            let last = row.len() - 1;
            close(
                row.length() - row.centres()[last],
                contact_distance(row.sphere_diameters()[last], row.sphere_diameters()[0]),
                1e-15,
                name,
            );
        }
        for rec in v["bed_row"]["counts"].as_array().unwrap() {
            let (d, f) = (nums(rec, "class_diameters"), nums(rec, "F"));
            let n = class_counts(&d, &f, num(rec, "L_target"));
            let want: Vec<u32> = rec["n_i"]
                .as_array()
                .unwrap()
                .iter()
                .map(|n| n.as_u64().unwrap() as u32)
                .collect();
            assert_eq!(n, want, "{}", rec["note"]);
            let order: Vec<u8> = n
                .iter()
                .enumerate()
                .flat_map(|(i, &c)| std::iter::repeat_n(i as u8, c as usize))
                .collect();
            close(
                BedRow::from_order(&d, order).length(),
                num(rec, "L"),
                1e-12,
                "L",
            );
        }
    }

    #[test]
    fn graded_envelopes_and_owners_match_the_vectors() {
        let v = graded();
        let recs = v["envelope"].as_array().unwrap();
        assert!(recs.len() > 20);
        for rec in recs {
            let (row, _) = graded_bed(rec["bed"].as_str().unwrap());
            let (x, d_j) = (num(rec, "x"), num(rec, "d_j"));
            let p = row.envelope(x, d_j);
            let what = format!("class {} at x = {x}", rec["grain_class"]);
            close(p.height, num(rec, "y_c"), 1e-12, &what);
            assert_eq!(p.owner as u64, rec["owner_k"].as_u64().unwrap(), "{what}");
            close(
                row.sphere_diameters()[p.owner],
                num(rec, "owner_d"),
                0.0,
                &what,
            );
            close(p.reach, num(rec, "R_jk"), 1e-15, &what);
        }
    }

    #[test]
    fn graded_candidates_sit_at_their_owners_crest() {
        let v = graded();
        for rec in v["candidate"].as_array().unwrap() {
            let (row, _) = graded_bed(rec["bed"].as_str().unwrap());
            let (x, d_i) = (num(rec, "x"), num(rec, "d_i"));
            let what = format!("class {} at x = {x}", rec["grain_class"]);
            let p = row.envelope(x, d_i);
            assert_eq!(p.owner as u64, rec["owner_k"].as_u64().unwrap(), "{what}");
            close(
                row.candidate_height(x, d_i),
                num(rec, "centre_y"),
                1e-15,
                &what,
            );
            close(p.height, num(rec, "envelope_y_c"), 1e-12, &what);
            assert!(row.candidate_height(x, d_i) >= p.height, "{what}");
        }
    }

    #[test]
    fn a_one_class_row_is_the_uniform_bed() {
        let d = 0.004;
        let row = BedRow::from_order(&[d], vec![0; 47]);
        let bed = Bed::uniform(d);
        for k in 0..47 {
            assert_eq!(row.centres()[k], bed.nearest_sphere(k as f64 * d).x);
        }
        assert_eq!(row.length(), 47.0 * d);
        for i in 0..400 {
            let x = -0.01 + 0.00057 * f64::from(i);
            close(row.envelope(x, d).height, bed.envelope(x, d), 1e-15, "y_c");
        }
    }

    #[test]
    fn the_row_finds_the_sphere_at_any_x_and_the_nearest_of_a_class() {
        let row = BedRow::drawn(&[0.0005, 0.002, 0.008, 0.016], &[40, 30, 12, 3], 7);
        let (n, l) = (row.len() as i64, row.length());
        // every bucket edge, every centre and points between, over periods
        let mut xs: Vec<f64> = row.centres().to_vec();
        xs.extend((0..=2000).map(|i| f64::from(i) * l / 2000.0));
        xs.extend(row.centres().iter().map(|c| c.next_up()));
        for x in xs.clone() {
            for period in [-3.0, -1.0, 0.0, 1.0, 5.0] {
                let x = x + period * l;
                let j = row.index_near(x);
                let p = (x / l).floor();
                let xw = x - p * l;
                let k = row
                    .centres()
                    .partition_point(|&c| c <= xw)
                    .saturating_sub(1);
                assert_eq!(j, p as i64 * n + k as i64, "x = {x}");
            }
        }
        for j in -400..400i64 {
            for class in 0..4 {
                let is = |j: i64| usize::from(row.order()[j.rem_euclid(n) as usize]) == class;
                let fwd = row.next_of_class(class, j, true).unwrap();
                let back = row.next_of_class(class, j, false).unwrap();
                assert!(
                    fwd >= j && is(fwd) && (j..fwd).all(|q| !is(q)),
                    "{j} {class}"
                );
                assert!(
                    back <= j && is(back) && (back + 1..=j).all(|q| !is(q)),
                    "{j} {class}"
                );
            }
        }
        assert_eq!(row.next_of_class(4, 0, true), None);
    }

    #[test]
    fn the_bed_order_is_a_seeded_permutation_of_the_counts() {
        let counts = [50, 13];
        let a = BedRow::drawn(&[0.002, 0.008], &counts, 1);
        let b = BedRow::drawn(&[0.002, 0.008], &counts, 1);
        let c = BedRow::drawn(&[0.002, 0.008], &counts, 2);
        assert_eq!(a, b);
        assert_ne!(a.order(), c.order());
        assert_eq!(a.class_counts(), vec![50, 13]);
        // shuffled, not sorted
        assert!(a.order().windows(2).any(|w| w[0] > w[1]));
        close(a.length(), 0.204, 1e-12, "L");
    }
}

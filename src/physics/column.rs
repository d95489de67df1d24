//! The horizontally averaged fluid column of the two-way coupled flow
//! (MODEL.md §12): a 1-D mixing-length RANS on a uniform grid, advanced by
//! one implicit (tridiagonal) solve per update, whose momentum sink is the
//! grains' drag. Heights here are `z = y − y0` above the log-law zero.
//!
//! No allocation after [`Column::new`]: every update reuses the scratch
//! arrays, and the solve is the Thomas algorithm, O(cells).

use std::ops::Range;

/// Grid and physical constants of the column (MODEL.md §12).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColumnGrid {
    /// Wall `z0 = k_s·exp(−κ·A_r)`, m above `y0`.
    pub z0: f64,
    /// Free surface `z = h`, m above `y0`.
    pub depth: f64,
    /// Column height `H = h − z0`, m.
    pub height: f64,
    /// Cells `n = round(H/(d/c))`.
    pub n: usize,
    /// Cell height `Δy = H/n`, m.
    pub dy: f64,
    /// Driving `G = u*²/H`, m/s².
    pub driving: f64,
    /// Von Kármán constant `κ`.
    pub kappa: f64,
    /// Shear velocity `u*`, m/s.
    pub shear_velocity: f64,
}

impl ColumnGrid {
    /// The grid of MODEL.md §12 for a flow of shear velocity `u*`, depth `h`
    /// above `y0`, roughness `k_s`, log-law constants `κ`, `A_r`, and
    /// `cells_per_d` cells per grain diameter `d`.
    pub fn new(
        shear_velocity: f64,
        depth: f64,
        kappa: f64,
        log_law_constant: f64,
        roughness_height: f64,
        d: f64,
        cells_per_d: f64,
    ) -> ColumnGrid {
        // MODEL §12: z0 = k_s·exp(−κ·A_r), H = h − z0, n = round(H/(d/c)), Δy = H/n
        let z0 = crate::formulas::roughness_length(roughness_height, kappa, log_law_constant);
        let height = depth - z0;
        let n = ((height / (d / cells_per_d)).round() as usize).max(1);
        ColumnGrid {
            z0,
            depth,
            height,
            n,
            dy: height / n as f64,
            // MODEL §12: G = u*²/H
            driving: shear_velocity * shear_velocity / height,
            kappa,
            shear_velocity,
        }
    }

    /// Centre of cell `j`, `z_j = z0 + (j + ½)·Δy`, m above `y0`.
    #[inline]
    pub fn centre(&self, j: usize) -> f64 {
        self.z0 + (j as f64 + 0.5) * self.dy
    }

    /// Mixing length `l_m(z) = κ·z·sqrt((h − z)/H)` (MODEL §12).
    #[inline]
    pub fn mixing_length(&self, z: f64) -> f64 {
        self.kappa * z * ((self.depth - z).max(0.0) / self.height).sqrt()
    }

    /// The rough-wall log law `U = (u*/κ)·ln(z/z0)` at `z`, m/s.
    #[inline]
    pub fn log_law(&self, z: f64) -> f64 {
        crate::formulas::log_law_of_roughness_length(self.shear_velocity, self.kappa, z, self.z0)
    }

    /// Wall-function factor `(κ/ln(z_c0/z0))²` of `c_w` (MODEL §12).
    #[inline]
    fn wall_factor(&self) -> f64 {
        let k = self.kappa / (self.centre(0) / self.z0).ln();
        k * k
    }

    /// Fraction of the volume of a sphere of radius `r` centred at `zc` in
    /// each cell it spans, added into `out[j]` times `weight` (MODEL §12:
    /// `π·(r²(b − a) − (b³ − a³)/3)` between heights `a`, `b` relative to the
    /// centre, clipped to `[−r, r]`; a part outside the column goes to the
    /// end cell it sticks out of). Returns the first and last cell touched.
    pub fn spread_sphere(&self, zc: f64, r: f64, weight: f64, out: &mut [f64]) -> (usize, usize) {
        let last = self.n - 1;
        // the cell holding z: floor((z − z0)/Δy) clipped to [0, n − 1]; the
        // saturating cast truncates, which is the floor for z ≥ z0 and 0 below
        let cell = |z: f64| (((z - self.z0) / self.dy) as usize).min(last);
        let (lo, hi) = (cell(zc - r), cell(zc + r));
        // The volume below height t = s·r relative to the centre, over the
        // sphere's (4/3)·π·r³, is (2 + 3s − s³)/4 with s clipped to [−1, 1]
        // (the §12 slice volume from −r to t); each cell's share is the
        // difference at its two faces, each face evaluated once, and the
        // constant 2/4 cancels. Faces are s_j = (z0 + j·Δy − zc)/r.
        let inv_r = 1.0 / r;
        let w = 0.25 * weight;
        let cumulative = |j: usize| {
            let s = ((self.z0 + j as f64 * self.dy - zc) * inv_r).clamp(-1.0, 1.0);
            s * (3.0 - s * s)
        };
        let mut at_lower = if lo == 0 { -2.0 } else { cumulative(lo) };
        let (cells, top) = out[lo..=hi].split_at_mut(hi - lo);
        for (k, slot) in cells.iter_mut().enumerate() {
            let at_upper = cumulative(lo + k + 1);
            *slot += w * (at_upper - at_lower);
            at_lower = at_upper;
        }
        let at_top = if hi == last { 2.0 } else { cumulative(hi + 1) };
        top[0] += w * (at_top - at_lower);
        (lo, hi)
    }
}

/// The grains' sources of an update gathered as moments per height interval
/// and spread over the cells once (MODEL.md §12's volume spreading, summed
/// before it is spread).
///
/// The §12 spread of one grain is a difference of its cumulative volume
/// fraction at the cell faces, `(2 + 3s − s³)/4` with `s = (z_face − z_c)/r`
/// clipped to `[−1, 1]`. Between the points `z_face ± r` that quantity is,
/// face by face, either a constant (±1 after the clip) or one cubic in the
/// centre height `z_c`. So the heights are cut at every face and every
/// `face ± r` (up to three intervals per cell); within one interval the sum
/// over its grains of `weight·(3s − s³)` at any face is a cubic in the face's
/// height whose coefficients are the first four moments of the grains'
/// heights (taken about the interval's lower end, in units of `r`, so that
/// the cubic stays well conditioned). [`SourceMoments::add`] costs a few
/// operations per grain; [`SourceMoments::spread_into`] spreads each
/// interval that received grains as a single sphere would be spread. The
/// result equals the grain-by-grain [`ColumnGrid::spread_sphere`] up to
/// round-off, which a test checks on real coupled runs.
#[derive(Debug, Clone)]
pub struct SourceMoments {
    grid: ColumnGrid,
    /// Cell heights per radius, `Δy/r`.
    dy_over_r: f64,
    /// `r/Δy`.
    r_over_dy: f64,
    /// `1/Δy`, 1/m.
    inv_dy: f64,
    /// Lower ends of the intervals within a cell, in cells: 0, and the
    /// fractional parts of `±r/Δy` in increasing order; then 1.
    offsets: [f64; 4],
    /// Index of the lowest cell of the lattice (below the wall: negative).
    first_cell: i64,
    /// Lattice cells covered: a grain outside them touches no interior face.
    cells: i64,
    /// `Σ w·[1, τ, τ², τ³]` per interval, `τ` the height above its lower end
    /// over `r`.
    moments: Vec<[f64; 4]>,
    used: Vec<bool>,
    touched: Vec<u32>,
    /// Weights of grains wholly below (above) every interior face: they go
    /// to the first (last) cell.
    below: f64,
    above: f64,
}

impl SourceMoments {
    /// Moments for spheres of radius `r` on `grid`, none gathered yet.
    pub fn new(grid: ColumnGrid, r: f64) -> SourceMoments {
        let r_over_dy = r / grid.dy;
        let frac = r_over_dy - r_over_dy.floor();
        let (o1, o2) = if frac <= 1.0 - frac {
            (frac, 1.0 - frac)
        } else {
            (1.0 - frac, frac)
        };
        let n = grid.n as f64;
        // the lowest interior face is 1, the highest n − 1: a grain whose
        // centre lies more than r below face 1 or above face n − 1 (with a
        // whole cell of margin) reaches none of them
        let first_cell = (1.0 - r_over_dy).floor() as i64 - 1;
        let last_cell = ((n - 1.0) + r_over_dy).ceil() as i64 + 1;
        let cells = last_cell - first_cell + 1;
        SourceMoments {
            grid,
            dy_over_r: grid.dy / r,
            r_over_dy,
            inv_dy: 1.0 / grid.dy,
            offsets: [0.0, o1, o2, 1.0],
            first_cell,
            cells,
            moments: vec![[0.0; 4]; 3 * cells as usize],
            used: vec![false; 3 * cells as usize],
            touched: Vec::new(),
            below: 0.0,
            above: 0.0,
        }
    }

    /// Gather one sphere centred at height `zc` with `weight`.
    #[inline]
    pub fn add(&mut self, zc: f64, weight: f64) {
        let u = (zc - self.grid.z0) * self.inv_dy; // height in cells
        let whole = floor_to_int(u);
        let cell = whole as f64;
        let k = whole - self.first_cell;
        if k < 0 {
            self.below += weight;
            return;
        }
        if k >= self.cells {
            self.above += weight;
            return;
        }
        let phi = u - cell;
        let sub = usize::from(phi >= self.offsets[1]) + usize::from(phi >= self.offsets[2]);
        let bin = 3 * k as usize + sub;
        let tau = (u - (cell + self.offsets[sub])) * self.dy_over_r;
        let (t2, w) = (tau * tau, weight);
        let m = &mut self.moments[bin];
        m[0] += w;
        m[1] += w * tau;
        m[2] += w * t2;
        m[3] += w * t2 * tau;
        if !self.used[bin] {
            self.used[bin] = true;
            self.touched.push(bin as u32);
        }
    }

    /// Add the spread of everything gathered, times `scale`, into `out`
    /// (one value per cell, as [`ColumnGrid::spread_sphere`] adds) and start
    /// afresh. Returns the cells added into (outside them `out` is as it
    /// was), so that a caller can clear just those.
    pub fn spread_into(&mut self, out: &mut [f64], scale: f64) -> Range<usize> {
        let n = self.grid.n;
        let quarter = 0.25 * scale;
        let last = n as i64 - 1;
        let (mut lo, mut hi) = (n, 0); // the cells added into, lo ..= hi
        for &bin in &self.touched {
            let bin = bin as usize;
            let [m0, m1, m2, m3] = self.moments[bin];
            self.moments[bin] = [0.0; 4];
            self.used[bin] = false;
            let cell = (bin / 3) as i64 + self.first_cell;
            let sub = bin % 3;
            let lower = cell as f64 + self.offsets[sub]; // in cells above z0
            let mid = 0.5 * (lower + cell as f64 + self.offsets[sub + 1]);
            // faces j with |z_j − z| < r for every z of the interval
            let j1 = floor_to_int(mid - self.r_over_dy) + 1;
            let j2 = -floor_to_int(-(mid + self.r_over_dy)) - 1;
            // faces 1 … n − 1 within r of all of it: ja … jb; the face below
            // ja is −2·m0 (it is the wall, or r or more below the interval),
            // the face above jb is +2·m0 (the surface, or r or more above)
            let (ja, jb) = (j1.max(1), j2.min(last));
            if ja > jb {
                // no such face: the interval's spheres lie in one cell, the
                // one below j1 (clipped to the column)
                let cell = (j1 - 1).clamp(0, last) as usize;
                out[cell] += quarter * 4.0 * m0;
                (lo, hi) = (lo.min(cell), hi.max(cell));
                continue;
            }
            let (ja, jb) = (ja as usize, jb as usize);
            (lo, hi) = (lo.min(ja - 1), hi.max(jb));
            // Σ w·(3s − s³), s = D − τ, D = (z_j − lower)/r, as a cubic V(D)
            // (times ¼·scale), at the faces D_a + k·h, h = Δy/r, k = 0 … jb − ja
            let (c3, c2, c1, c0) = (
                -quarter * m0,
                3.0 * quarter * m1,
                3.0 * quarter * (m0 - m2),
                quarter * (m3 - 3.0 * m1),
            );
            let edge = 2.0 * quarter * m0; // the faces below ja and above jb
            let cubic = |d: f64| ((c3 * d + c2) * d + c1) * d + c0;
            let h = self.dy_over_r;
            let (da, db) = ((ja as f64 - lower) * h, (jb as f64 - lower) * h);
            out[ja - 1] += cubic(da) + edge;
            out[jb] += edge - cubic(db);
            // the cells between, V(D + h) − V(D) from D = D_a on: a quadratic
            // in k, by forward differences (exact for a quadratic; each from
            // the coefficients, not from differences of values)
            let mut step = h * (c3 * (3.0 * da * (da + h) + h * h) + c2 * (2.0 * da + h) + c1);
            let mut step_change = h * h * (6.0 * c3 * (da + h) + 2.0 * c2);
            let third = 6.0 * c3 * h * h * h;
            for slot in &mut out[ja..jb] {
                *slot += step;
                step += step_change;
                step_change += third;
            }
        }
        self.touched.clear();
        if self.below != 0.0 {
            out[0] += scale * self.below;
            lo = 0; // hi ≥ 0 already
        }
        if self.above != 0.0 {
            out[n - 1] += scale * self.above;
            lo = lo.min(n - 1);
            hi = n - 1;
        }
        (self.below, self.above) = (0.0, 0.0);
        if lo > hi {
            0..0
        } else {
            lo..hi + 1
        }
    }
}

/// `Σ x`, in four interleaved partial sums (four independent additions per
/// round instead of one chain of them).
fn sum(x: &[f64]) -> f64 {
    let mut parts = [0.0; 4];
    let mut quads = x.chunks_exact(4);
    for q in quads.by_ref() {
        for (p, v) in parts.iter_mut().zip(q) {
            *p += v;
        }
    }
    let rest: f64 = quads.remainder().iter().sum();
    (parts[0] + parts[1]) + (parts[2] + parts[3]) + rest
}

/// `⌊x⌋` as an integer (saturating; 0 for NaN), without a call to `floor`
/// (the baseline x86-64 target has no rounding instruction).
#[inline(always)]
fn floor_to_int(x: f64) -> i64 {
    let t = x as i64;
    t - i64::from(t as f64 > x)
}

/// Both sides of the discrete sum rule of one update (MODEL §12), m²/s²:
/// `Σ (U_j − U°_j)·Δy/Δt_f` and `G·H − c_w·U_0 − Σ F_j·Δy`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SumRule {
    /// Momentum change of the column per unit time and area, `Σ ΔU·Δy/Δt_f`.
    pub momentum_change: f64,
    /// Driving minus wall stress minus drag, `G·H − τ_w/ρ − Σ F·Δy`.
    pub forcing: f64,
    /// Wall stress over density `τ_w/ρ = c_w·U_0`, m²/s².
    pub wall_stress: f64,
    /// Grain-borne stress over density `Σ F_j·Δy`, m²/s².
    pub drag: f64,
}

/// The column's profile and the solver's scratch space.
#[derive(Debug, Clone)]
pub struct Column {
    /// Grid and constants.
    pub grid: ColumnGrid,
    /// `U_j` at the cell centres, m/s.
    pub u: Vec<f64>,
    /// `l_m²` at the interior faces `z_{j+½}`, `j = 0 … n−2`, m².
    lm2: Vec<f64>,
    /// `l_m²·Δt_f/Δy³` at the interior faces for `scaled_for = Δt_f`.
    lm2_scaled: Vec<f64>,
    scaled_for: f64,
    /// `(κ/ln(z_c0/z0))²`, the wall-function factor of `c_w`.
    wall_factor: f64,
    /// The solve's scratch: per row `[R_j, r_j]`, `1/d'_j` times the
    /// eliminated right-hand side and the coupling to the next row,
    /// `x_j = R_j + r_j·x_next`.
    reduced: Vec<[f64; 2]>,
}

/// One sweep of the elimination in [`Column::update`]: the last row's
/// `x = R + r·x_next`.
struct Elimination {
    reduced: f64,
    coupling: f64,
}

impl Elimination {
    fn new() -> Elimination {
        Elimination {
            reduced: 0.0,
            coupling: 0.0,
        }
    }

    /// Eliminate the next row, `diag·x − done·x_done − next·x_next = rhs`,
    /// whose neighbour `x_done` was the previous row: returns `[R, r]` with
    /// `x = R + r·x_next`. The pivot `diag − done·r_done` is at least 1
    /// (the rows are diagonally dominant: `r_done < 1`), so one division
    /// per row and no rescaling.
    #[inline(always)]
    fn row(&mut self, diag: f64, done: f64, next: f64, rhs: f64) -> [f64; 2] {
        let inverse_pivot = 1.0 / (diag - done * self.coupling);
        self.reduced = (rhs + done * self.reduced) * inverse_pivot;
        self.coupling = next * inverse_pivot;
        [self.reduced, self.coupling]
    }
}

impl Column {
    /// A column on `grid` starting at the log law at the cell centres.
    pub fn new(grid: ColumnGrid) -> Column {
        let n = grid.n;
        let lm2: Vec<f64> = (0..n.saturating_sub(1))
            .map(|j| {
                let l = grid.mixing_length(grid.z0 + (j + 1) as f64 * grid.dy);
                l * l
            })
            .collect();
        Column {
            u: (0..n).map(|j| grid.log_law(grid.centre(j))).collect(),
            grid,
            lm2_scaled: vec![0.0; lm2.len()],
            lm2,
            scaled_for: f64::NAN,
            wall_factor: grid.wall_factor(),
            reduced: vec![[0.0; 2]; n],
        }
    }

    /// Wall stress over density of the current profile, `c_w·U_0`, m²/s².
    pub fn wall_stress(&self) -> f64 {
        self.wall_factor * self.u[0].abs() * self.u[0]
    }

    /// One implicit Euler update of `Δt_f` with the source `F_j` (m/s²) per
    /// cell (MODEL §12), coefficients from the profile before it; returns
    /// both sides of the sum rule.
    ///
    /// The matrix is symmetric tridiagonal, `−α_{j−½}, 1 + α_{j−½} + α_{j+½},
    /// −α_{j+½}`. It is eliminated from both ends at once towards the middle
    /// row `m = n/2` (a twisted factorisation: two independent recurrences,
    /// which the processor overlaps, each half as long as one Thomas sweep),
    /// and the back substitution runs from the middle outwards.
    pub fn update(&mut self, source: &[f64], dt_f: f64) -> SumRule {
        let g = self.grid;
        let n = g.n;
        assert_eq!(source.len(), n, "one source value per cell");
        if self.scaled_for.to_bits() != dt_f.to_bits() {
            let s = dt_f / (g.dy * g.dy * g.dy);
            for (scaled, lm2) in self.lm2_scaled.iter_mut().zip(&self.lm2) {
                *scaled = lm2 * s;
            }
            self.scaled_for = dt_f;
        }
        // wall: φ_{−½} = c_w·U_0, c_w = (κ/ln(z_c0/z0))²·|U°_0|
        let c_w = self.wall_factor * self.u[0].abs();
        let u = &mut self.u[..n];
        let source = &source[..n];
        // row j, with the coefficients from U° (MODEL §12):
        // (U_j − U°_j)/Δt_f = (φ_{j+½} − φ_{j−½})/Δy + G − F_j, i.e.
        // −α_{j−½}·U_{j−1} + (1 + α_{j−½} + α_{j+½})·U_j − α_{j+½}·U_{j+1}
        //   = U°_j + Δt_f·(G − F_j),
        // α_{j+½} = ν_{j+½}·Δt_f/Δy², ν_{j+½} = l_m²·|U°_{j+1} − U°_j|/Δy,
        // α_{n−½} = 0 (surface), α_{−½} = c_w·Δt_f/Δy (wall, diagonal only)
        let lm2_scaled = &self.lm2_scaled[..n - 1];
        // α_{j+½} and the right-hand side of row j, computed where the sweeps
        // reach them (in the shadow of the elimination's dependent divisions)
        let alpha = |below: f64, above: f64, lm2_scaled: f64| lm2_scaled * (above - below).abs();
        let rhs = |u_j: f64, f_j: f64| u_j + dt_f * (g.driving - f_j);
        let m = n / 2;
        // rows 0 … m−1 from the wall up (x_j = R_j + r_j·x_{j+1}) and rows
        // n−1 … m+1 from the surface down (x_j = R_j + r_j·x_{j−1}), as
        // [R_j, r_j]; reduced[m] is not used
        let (reduced_low, reduced_high) = self.reduced[..n].split_at_mut(m);
        let reduced_high = &mut reduced_high[1..];
        let (mut up, mut down) = (Elimination::new(), Elimination::new());
        // α_{j−½} of the upward sweep on the diagonal (at row 0 the wall's)
        // and as the coupling to row j−1 (none at the wall)
        let mut below = c_w * dt_f / g.dy;
        let mut up_coupling = 0.0;
        // α_{j+½} of the downward sweep (surface)
        let mut above = 0.0;
        // row j of the up sweep: U°_j, U°_{j+1}, l_m²… of face j+½, F_j
        let mut ups = reduced_low
            .iter_mut()
            .zip(u[..m].iter().zip(&u[1..=m]))
            .zip(lm2_scaled[..m].iter().zip(&source[..m]));
        // row j of the down sweep: U°_j, U°_{j−1}, l_m²… of face j−½, F_j
        let downs = reduced_high
            .iter_mut()
            .rev()
            .zip(u[m + 1..].iter().rev().zip(u[m..n - 1].iter().rev()))
            .zip(
                lm2_scaled[m..]
                    .iter()
                    .rev()
                    .zip(source[m + 1..].iter().rev()),
            );
        // the two sweeps side by side (`downs` first: its n − 1 − m ≤ m rows
        // end first, and then `ups` is not advanced), then the up sweep's
        // last row if any
        for (
            ((down_row, (&u_down, &u_next)), (&l_down, &f_down)),
            ((up_row, (&u_up, &u_above)), (&l_up, &f_up)),
        ) in downs.zip(ups.by_ref())
        {
            let a_up = alpha(u_up, u_above, l_up);
            *up_row = up.row(1.0 + below + a_up, up_coupling, a_up, rhs(u_up, f_up));
            (below, up_coupling) = (a_up, a_up);
            let a_down = alpha(u_next, u_down, l_down);
            *down_row = down.row(1.0 + a_down + above, above, a_down, rhs(u_down, f_down));
            above = a_down;
        }
        for ((up_row, (&u_up, &u_above)), (&l_up, &f_up)) in ups {
            let a_up = alpha(u_up, u_above, l_up);
            *up_row = up.row(1.0 + below + a_up, up_coupling, a_up, rhs(u_up, f_up));
            (below, up_coupling) = (a_up, a_up);
        }
        // the middle row m, both neighbours eliminated (rows_down ≤ m; for
        // m = 0, `below` is the wall term and there is no row below)
        let [r_below, c_below] = reduced_low.last().copied().unwrap_or([0.0, 0.0]);
        // α_{m+½} (the down sweep's last, if it ran)
        let (a_above, [r_above, c_above]) = match reduced_high.first() {
            Some(&reduced) => (above, reduced),
            None => (0.0, [0.0, 0.0]),
        };
        let x_m = (rhs(u[m], source[m]) + up_coupling * r_below + a_above * r_above)
            / (1.0 + below + a_above - up_coupling * c_below - a_above * c_above);
        let (u_low, u_rest) = u.split_at_mut(m);
        let (u_m, u_high) = u_rest.split_first_mut().expect("m < n");
        let (mut change_up, mut change_down) = (x_m - *u_m, 0.0);
        *u_m = x_m;
        let (mut x_up, mut x_down) = (x_m, x_m);
        // back substitution from the middle outwards, both sides at once
        let mut lows = reduced_low.iter().rev().zip(u_low.iter_mut().rev());
        for ((&[r, c], u_i), (&[r_low, c_low], u_j)) in reduced_high
            .iter()
            .zip(u_high.iter_mut())
            .zip(lows.by_ref())
        {
            x_down = r + c * x_down;
            change_down += x_down - *u_i;
            *u_i = x_down;
            x_up = r_low + c_low * x_up;
            change_up += x_up - *u_j;
            *u_j = x_up;
        }
        for (&[r, c], u_j) in lows {
            x_up = r + c * x_up;
            change_up += x_up - *u_j;
            *u_j = x_up;
        }
        let drag = sum(source) * g.dy;
        let wall_stress = c_w * self.u[0];
        SumRule {
            momentum_change: (change_up + change_down) * g.dy / dt_f,
            forcing: g.driving * g.height - wall_stress - drag,
            wall_stress,
            drag,
        }
    }

    /// Set the profile to the column's grain-free steady state `U_h,clear`
    /// (MODEL.md §12), solved directly rather than marched: at a steady
    /// state without source, every row of the update says that the stress
    /// at a face balances the driving of the cells above it,
    /// `φ_{j+½} = G·(n − 1 − j)·Δy` (`φ_{n−½} = 0` at the surface) and, at
    /// the wall, `c_w·U_0 = G·H = u*²`. With the coefficients of the steady
    /// profile itself (`ν_{j+½} ∝ |U_{j+1} − U_j|`, `c_w ∝ |U_0|`), each is
    /// one quadratic in one unknown: `U_0 = u*·ln(z_c0/z0)/κ` and
    /// `U_{j+1} − U_j = sqrt(G·(n − 1 − j)·Δy³)/l_m(z_{j+½})`. This is the
    /// fixed point the march of §12 (`Δt_f = 0.05 s` until the largest
    /// change is below 1e-13 m/s) converges to, found in O(cells) without
    /// iterating; `update` from it without source changes `U` by round-off.
    pub fn set_clear_water(&mut self) {
        let g = self.grid;
        let n = g.n;
        // wall: (κ/ln(z_c0/z0))²·U_0² = G·H
        let mut u = (g.driving * g.height / self.wall_factor).sqrt();
        self.u[0] = u;
        for j in 0..n - 1 {
            // interior face j+½: l_m²·(ΔU)²/Δy² = G·(n − 1 − j)·Δy
            let stress = g.driving * (n - 1 - j) as f64 * g.dy;
            u += g.dy * stress.sqrt() / g.mixing_length(g.z0 + (j + 1) as f64 * g.dy);
            self.u[j + 1] = u;
        }
    }
}

/// Thomas algorithm for `lower[j]·x[j−1] + diag[j]·x[j] + upper[j]·x[j+1] =
/// rhs[j]` (`lower[0]`, `upper[n−1]` unused); `diag` (left holding the
/// reciprocals of the eliminated diagonal) and `rhs` are overwritten.
/// Stable here: the matrix is diagonally dominant.
pub fn solve_tridiagonal(
    lower: &[f64],
    diag: &mut [f64],
    upper: &[f64],
    rhs: &mut [f64],
    x: &mut [f64],
) {
    // forward sweep keeping 1/diag in `diag` (one division per row)
    let n = diag.len();
    diag[0] = 1.0 / diag[0];
    for j in 1..n {
        let m = lower[j] * diag[j - 1];
        diag[j] = 1.0 / (diag[j] - m * upper[j - 1]);
        rhs[j] -= m * rhs[j - 1];
    }
    x[n - 1] = rhs[n - 1] * diag[n - 1];
    for j in (0..n - 1).rev() {
        x[j] = (rhs[j] - upper[j] * x[j + 1]) * diag[j];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tridiagonal_solves_a_known_system() {
        // [2 -1 0; -1 2 -1; 0 -1 2] x = [1 0 1] -> x = [1 1 1]
        let lower = [0.0, -1.0, -1.0];
        let upper = [-1.0, -1.0, 0.0];
        let mut diag = [2.0, 2.0, 2.0];
        let mut rhs = [1.0, 0.0, 1.0];
        let mut x = [0.0; 3];
        solve_tridiagonal(&lower, &mut diag, &upper, &mut rhs, &mut x);
        for v in x {
            assert!((v - 1.0).abs() < 1e-15, "{x:?}");
        }
    }

    #[test]
    fn update_is_the_thomas_solve_of_the_assembled_rows_also_on_fine_grids() {
        // 2,000 cells per d: α up to ≈ 1e6 (stiff rows); columns of 1, 2,
        // 3 and 5 cells (no row, or one, on a side of the middle)
        for cells_per_d in [20.0, 2000.0, 0.05, 0.1, 0.2, 0.35] {
            let g = ColumnGrid::new(0.116, 0.0605, 0.4, 8.5, 0.004, 0.004, cells_per_d);
            let mut c = Column::new(g);
            let n = g.n;
            let source: Vec<f64> = (0..n).map(|j| 0.3 * (j as f64 * 0.01).sin()).collect();
            let (dt_f, u0) = (0.01, c.u.clone());
            // the rows of MODEL §12 assembled as before the fused solve
            let alpha = |j: usize| -> f64 {
                if j + 1 == n {
                    return 0.0;
                }
                let l = g.mixing_length(g.z0 + (j + 1) as f64 * g.dy);
                l * l * (u0[j + 1] - u0[j]).abs() * dt_f / (g.dy * g.dy * g.dy)
            };
            let wall = g.wall_factor() * u0[0].abs() * dt_f / g.dy;
            let lower: Vec<f64> = (0..n)
                .map(|j| if j == 0 { 0.0 } else { -alpha(j - 1) })
                .collect();
            let upper: Vec<f64> = (0..n).map(|j| -alpha(j)).collect();
            let mut diag: Vec<f64> = (0..n)
                .map(|j| 1.0 + if j == 0 { wall } else { alpha(j - 1) } + alpha(j))
                .collect();
            let mut rhs: Vec<f64> = (0..n)
                .map(|j| u0[j] + dt_f * (g.driving - source[j]))
                .collect();
            let (diag0, rhs0) = (diag.clone(), rhs.clone());
            let mut expected = vec![0.0; n];
            solve_tridiagonal(&lower, &mut diag, &upper, &mut rhs, &mut expected);
            let rule = c.update(&source, dt_f);
            // largest row residual |A·x − b|, for the reference and for ours
            let residual = |x: &[f64]| {
                (0..n)
                    .map(|j| {
                        let below = if j > 0 { lower[j] * x[j - 1] } else { 0.0 };
                        let above = if j + 1 < n { upper[j] * x[j + 1] } else { 0.0 };
                        (below + diag0[j] * x[j] + above - rhs0[j]).abs()
                    })
                    .fold(0.0, f64::max)
            };
            let (ours, thomas) = (residual(&c.u), residual(&expected));
            assert!(
                ours <= 4.0 * thomas + 1e-15,
                "{n} cells: residual {ours} vs Thomas {thomas}"
            );
            for (j, (&u, &e)) in c.u.iter().zip(&expected).enumerate() {
                // the rows are stiff (α up to ≈ 1e6 at 2,000 cells per d)
                assert!(
                    (u - e).abs() <= 1e-10 * e.abs(),
                    "{n} cells, U[{j}] = {u} vs {e}"
                );
            }
            assert!(
                (rule.momentum_change - rule.forcing).abs() < 1e-9,
                "{rule:?}"
            );
        }
    }

    #[test]
    fn the_direct_clear_water_state_is_where_the_march_of_section_12_ends() {
        // MODEL §12's procedure: march the update without source from the
        // log law with Δt_f = 0.05 s until the largest change is below 1e-13
        let g = ColumnGrid::new(0.116, 0.0605, 0.4, 8.5, 0.004, 0.004, 20.0);
        let mut marched = Column::new(g);
        let zeros = vec![0.0; g.n];
        let mut updates = 0;
        loop {
            let before = marched.u.clone();
            marched.update(&zeros, 0.05);
            updates += 1;
            let largest = (0..g.n)
                .map(|j| (marched.u[j] - before[j]).abs())
                .fold(0.0, f64::max);
            if largest < 1e-13 {
                break;
            }
            assert!(updates < 100_000, "the march does not converge");
        }
        let mut direct = Column::new(g);
        direct.set_clear_water();
        let worst = (0..g.n)
            .map(|j| (direct.u[j] / marched.u[j] - 1.0).abs())
            .fold(0.0, f64::max);
        eprintln!("{updates} updates of the march end {worst:e} (relative) from the direct state");
        for j in 0..g.n {
            let (a, b) = (direct.u[j], marched.u[j]);
            assert!(
                (a - b).abs() <= 1e-11 * b,
                "U[{j}]: {a} vs {b} after {updates} updates"
            );
        }
        // a fixed point of the update: one more without source moves it by round-off
        let before = direct.u.clone();
        direct.update(&zeros, 0.05);
        for (j, (&now, &was)) in direct.u.iter().zip(&before).enumerate() {
            // each row holds to ≈ ε·(1 + 2α)·U, α up to ≈ 900 at mid-depth
            let change = (now - was).abs();
            assert!(change <= 1e-12 * was, "U[{j}] changes by {change}");
        }
        // and the wall carries the whole driving, τ_w/ρ = G·H = u*²
        let wall = direct.wall_stress();
        assert!((wall - 0.116 * 0.116).abs() < 1e-15, "{wall}");
    }

    #[test]
    fn moments_spread_as_every_sphere_spread_alone() {
        use rand::{RngExt, SeedableRng};
        let paper = ColumnGrid::new(0.116, 0.0605, 0.4, 8.5, 0.004, 0.004, 20.0);
        // r/Δy a whole number (the ±r points fall on faces) and a half
        let whole = ColumnGrid {
            dy: 0.0002,
            n: 300,
            ..paper
        };
        let half = ColumnGrid {
            dy: 0.002 / 7.5,
            n: 226,
            ..paper
        };
        let coarse = ColumnGrid::new(0.116, 0.0605, 0.4, 8.5, 0.004, 0.004, 2.0);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        for g in [paper, whole, half, coarse] {
            let r = 0.002;
            let mut moments = SourceMoments::new(g, r);
            for round in 0..3 {
                let mut direct = vec![0.0; g.n];
                for k in 0..2_000 {
                    // some below the wall and above the surface, most near the bed
                    let zc = match k % 10 {
                        0 => rng.random::<f64>() * (g.depth + 4.0 * r) - 2.0 * r,
                        _ => g.z0 + 0.5 * r + rng.random::<f64>() * 6.0 * r,
                    };
                    let w = rng.random::<f64>() - 0.3;
                    g.spread_sphere(zc, r, w, &mut direct);
                    moments.add(zc, w);
                }
                let mut gathered = vec![0.0; g.n];
                moments.spread_into(&mut gathered, 1.0);
                let scale = direct.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                for j in 0..g.n {
                    assert!(
                        (gathered[j] - direct[j]).abs() <= 1e-13 * scale,
                        "{} cells, round {round}, cell {j}: {} vs {}",
                        g.n,
                        gathered[j],
                        direct[j]
                    );
                }
            }
        }
    }

    #[test]
    fn sphere_fractions_sum_to_one() {
        let g = ColumnGrid::new(0.116, 0.0605, 0.4, 8.5, 0.004, 0.004, 20.0);
        let mut out = vec![0.0; g.n];
        for zc in [0.0005, 0.003, 0.0301, 0.06] {
            out.iter_mut().for_each(|v| *v = 0.0);
            g.spread_sphere(zc, 0.002, 1.0, &mut out);
            let s: f64 = out.iter().sum();
            assert!((s - 1.0).abs() < 1e-12, "{zc}: {s}");
        }
    }
}

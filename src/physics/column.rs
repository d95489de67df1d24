//! The horizontally averaged fluid column of the two-way coupled flow
//! (MODEL.md §12): a 1-D mixing-length RANS on a uniform grid, advanced by
//! one implicit (tridiagonal) solve per update, whose momentum sink is the
//! grains' drag. Heights here are `z = y − y0` above the log-law zero.
//!
//! No allocation after [`Column::new`]: every update reuses the scratch
//! arrays, and the solve is the Thomas algorithm, O(cells).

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
        let z0 = roughness_height * (-kappa * log_law_constant).exp();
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
        self.shear_velocity / self.kappa * (z / self.z0).ln()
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
    /// Largest `|U_j − U°_j|` of the last update, m/s.
    last_change: f64,
    /// The solve's scratch: `1/d'_j` times the eliminated right-hand side,
    /// and the coupling `α_{j+½}/d'_j` to the cell above.
    reduced_rhs: Vec<f64>,
    reduced_upper: Vec<f64>,
}

/// Rescaling of the leading minors in [`Column::update`]: a power of two,
/// so that their ratios stay exact.
const MINOR_LIMIT: f64 = f64::from_bits((1023 + 600) << 52);
const MINOR_RESCALE: f64 = f64::from_bits((1023 - 600) << 52);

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
            last_change: 0.0,
            reduced_rhs: vec![0.0; n],
            reduced_upper: vec![0.0; n],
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
    /// −α_{j+½}`. The elimination (Thomas) is done with the pivots as ratios
    /// of leading minors, `d'_j = p_j/p_{j−1}`, `p_j = diag_j·p_{j−1} −
    /// α_{j−½}²·p_{j−2}`: no division in the chain from row to row.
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
        let reduced_rhs = &mut self.reduced_rhs[..n];
        let reduced_upper = &mut self.reduced_upper[..n];
        let lm2_scaled = &self.lm2_scaled[..n - 1];
        // row j, with the coefficients from U° (MODEL §12):
        // (U_j − U°_j)/Δt_f = (φ_{j+½} − φ_{j−½})/Δy + G − F_j, i.e.
        // −α_{j−½}·U_{j−1} + (1 + α_{j−½} + α_{j+½})·U_j − α_{j+½}·U_{j+1}
        //   = U°_j + Δt_f·(G − F_j),
        // α_{j+½} = ν_{j+½}·Δt_f/Δy², ν_{j+½} = l_m²·|U°_{j+1} − U°_j|/Δy,
        // α_{n−½} = 0 (surface), α_{−½} = c_w·Δt_f/Δy (wall, diagonal only)
        let mut below = c_w * dt_f / g.dy;
        let mut coupling_below = 0.0; // α_{j−½} between cells j−1 and j
        let (mut minor, mut minor_before) = (1.0, 0.0); // p_{j−1}, p_{j−2}
        let (mut inverse_pivot_below, mut eliminated_below) = (0.0, 0.0);
        let mut drag_sum = 0.0;
        for j in 0..n {
            let above = if j + 1 < n {
                lm2_scaled[j] * (u[j + 1] - u[j]).abs()
            } else {
                0.0
            };
            let diag = 1.0 + below + above;
            let rhs = u[j] + dt_f * (g.driving - source[j]);
            drag_sum += source[j];
            let next_minor = diag * minor - coupling_below * coupling_below * minor_before;
            let inverse_pivot = minor / next_minor;
            let eliminated = rhs + coupling_below * inverse_pivot_below * eliminated_below;
            reduced_rhs[j] = inverse_pivot * eliminated;
            reduced_upper[j] = above * inverse_pivot;
            (minor_before, minor) = (minor, next_minor);
            if minor > MINOR_LIMIT {
                minor *= MINOR_RESCALE;
                minor_before *= MINOR_RESCALE;
            }
            (inverse_pivot_below, eliminated_below) = (inverse_pivot, eliminated);
            (below, coupling_below) = (above, above);
        }
        let (mut x_above, mut change, mut largest) = (0.0, 0.0, 0.0_f64);
        for j in (0..n).rev() {
            let x = reduced_rhs[j] + reduced_upper[j] * x_above;
            let du = x - u[j];
            change += du;
            largest = largest.max(du.abs());
            u[j] = x;
            x_above = x;
        }
        self.last_change = largest;
        let drag = drag_sum * g.dy;
        let wall_stress = c_w * self.u[0];
        SumRule {
            momentum_change: change * g.dy / dt_f,
            forcing: g.driving * g.height - wall_stress - drag,
            wall_stress,
            drag,
        }
    }

    /// March without source (`Δt_f = 0.05 s`) until the largest change is
    /// below `1e-13` m/s (MODEL §12: the grain-free steady state `U_h,clear`).
    /// Returns the number of updates.
    pub fn march_to_clear_water(&mut self, zeros: &[f64]) -> usize {
        for k in 1..=1_000_000 {
            self.update(zeros, 0.05);
            if self.last_change < 1e-13 {
                return k;
            }
        }
        1_000_000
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
        // 2,000 cells per d: the leading minors of the elimination pass
        // 2^600 many times (rescaled); the solve must not notice
        for cells_per_d in [20.0, 2000.0] {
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

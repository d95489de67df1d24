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
        let cell = |z: f64| (((z - self.z0) / self.dy).floor().max(0.0) as usize).min(last);
        let (lo, hi) = (cell(zc - r), cell(zc + r));
        // volume below height t (relative to the centre), over π:
        // r²·t − t³/3 with t clipped to [−r, r]; each cell's share is the
        // difference at its two faces, each face evaluated once
        let below = |t: f64| {
            let t = t.clamp(-r, r);
            r * r * t - t * t * t / 3.0
        };
        let face = |j: usize| self.z0 + j as f64 * self.dy - zc;
        // sphere slice volume over the sphere's volume (4/3)·π·r³
        let scale = weight / (4.0 / 3.0 * r * r * r);
        let mut at_lower = if lo == 0 { below(-r) } else { below(face(lo)) };
        for (j, slot) in out.iter_mut().enumerate().take(hi + 1).skip(lo) {
            let at_upper = if j == last {
                below(r)
            } else {
                below(face(j + 1))
            };
            *slot += scale * (at_upper - at_lower);
            at_lower = at_upper;
        }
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
    previous: Vec<f64>,
    lower: Vec<f64>,
    diag: Vec<f64>,
    upper: Vec<f64>,
    rhs: Vec<f64>,
}

impl Column {
    /// A column on `grid` starting at the log law at the cell centres.
    pub fn new(grid: ColumnGrid) -> Column {
        let n = grid.n;
        let lm2 = (0..n.saturating_sub(1))
            .map(|j| {
                let l = grid.mixing_length(grid.z0 + (j + 1) as f64 * grid.dy);
                l * l
            })
            .collect();
        Column {
            u: (0..n).map(|j| grid.log_law(grid.centre(j))).collect(),
            grid,
            lm2,
            previous: vec![0.0; n],
            lower: vec![0.0; n],
            diag: vec![0.0; n],
            upper: vec![0.0; n],
            rhs: vec![0.0; n],
        }
    }

    /// Wall stress over density of the current profile, `c_w·U_0`, m²/s².
    pub fn wall_stress(&self) -> f64 {
        self.grid.wall_factor() * self.u[0].abs() * self.u[0]
    }

    /// One implicit Euler update of `Δt_f` with the source `F_j` (m/s²) per
    /// cell (MODEL §12), coefficients from the profile before it; returns
    /// both sides of the sum rule.
    pub fn update(&mut self, source: &[f64], dt_f: f64) -> SumRule {
        let g = self.grid;
        let n = g.n;
        debug_assert_eq!(source.len(), n);
        self.previous.copy_from_slice(&self.u);
        let u0 = &self.previous;
        // α_{j+½} = ν_{j+½}·Δt_f/Δy², ν_{j+½} = l_m²·|U°_{j+1} − U°_j|/Δy
        // (interior faces), kept in upper[j] (face above cell j); surface:
        // φ_{n−½} = 0
        let s = dt_f / (g.dy * g.dy * g.dy);
        for j in 0..n - 1 {
            self.upper[j] = self.lm2[j] * (u0[j + 1] - u0[j]).abs() * s;
        }
        self.upper[n - 1] = 0.0;
        // wall: φ_{−½} = c_w·U_0, c_w = (κ/ln(z_c0/z0))²·|U°_0|
        let c_w = g.wall_factor() * u0[0].abs();
        let mut below = c_w * dt_f / g.dy;
        for j in 0..n {
            let above = self.upper[j];
            self.lower[j] = -below;
            self.diag[j] = 1.0 + below + above;
            // (U_j − U°_j)/Δt_f = (φ_{j+½} − φ_{j−½})/Δy + G − F_j
            self.rhs[j] = u0[j] + dt_f * (g.driving - source[j]);
            below = above;
        }
        for a in self.upper.iter_mut() {
            *a = -*a;
        }
        solve_tridiagonal(
            &self.lower,
            &mut self.diag,
            &self.upper,
            &mut self.rhs,
            &mut self.u,
        );
        let mut change = 0.0;
        for (u, u_old) in self.u.iter().zip(&self.previous) {
            change += (u - u_old) * g.dy / dt_f;
        }
        let drag: f64 = source.iter().map(|f| f * g.dy).sum();
        let wall_stress = c_w * self.u[0];
        SumRule {
            momentum_change: change,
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
            let change = self
                .u
                .iter()
                .zip(&self.previous)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            if change < 1e-13 {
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

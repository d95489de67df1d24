//! The spread of a value between logs (seeds), shared by the tables, the
//! summary and the flow statistics: a leaf module, importing nothing.

/// Mean and sample standard deviation (ddof = 1; NaN below two values) of
/// the finite values.
pub fn mean_sd(v: impl IntoIterator<Item = f64>) -> (f64, f64, usize) {
    let v: Vec<f64> = v.into_iter().filter(|x| x.is_finite()).collect();
    let n = v.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, 0);
    }
    let m = v.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (m, f64::NAN, n);
    }
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1) as f64;
    (m, var.sqrt(), n)
}

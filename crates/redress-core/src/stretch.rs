//! Edge stretch against the rest garment and its percentiles.

use crate::position_adjust::Springs;
use glam::DVec3;

/// Stretch `(e,)` of every spring: `max(l / l0 − 1, 0)`.
pub fn stretch(x: &[DVec3], springs: &Springs) -> Vec<f64> {
    springs
        .edges
        .iter()
        .zip(&springs.rest)
        .map(|(e, &l0)| ((x[e[1] as usize] - x[e[0] as usize]).length() / l0 - 1.0).max(0.0))
        .collect()
}

/// The `q`-th percentile (0–100) with linear interpolation, as numpy's default.
pub fn percentile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let pos = (q / 100.0) * (v.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < v.len() {
        v[i] * (1.0 - f) + v[i + 1] * f
    } else {
        v[i]
    }
}

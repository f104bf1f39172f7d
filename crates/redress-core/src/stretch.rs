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
    // Two selections instead of a sort: the same two values in linear time (every dress
    // reports it, over every edge of the garment).
    let mut v = values.to_vec();
    let pos = (q.clamp(0.0, 100.0) / 100.0) * (v.len() - 1) as f64;
    let (i, f) = (pos.floor() as usize, pos - pos.floor());
    let (_, &mut lo, above) = v.select_nth_unstable_by(i, f64::total_cmp);
    match above.iter().copied().min_by(f64::total_cmp) {
        Some(hi) => lo * (1.0 - f) + hi * f,
        None => lo,
    }
}

#[cfg(test)]
mod tests {
    use super::percentile;

    /// numpy's linear percentile, by sorting.
    fn sorted_percentile(values: &[f64], q: f64) -> f64 {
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

    #[test]
    fn percentile_equals_the_sorted_answer() {
        let mut state = 12345u64;
        for n in [1usize, 2, 3, 10, 101, 1000] {
            let v: Vec<f64> = (0..n)
                .map(|_| {
                    state = state
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (state >> 11) as f64 / (1u64 << 53) as f64
                })
                .collect();
            for q in [0.0, 1.0, 50.0, 99.0, 99.9, 100.0] {
                assert_eq!(percentile(&v, q), sorted_percentile(&v, q), "n {n} q {q}");
            }
        }
        assert_eq!(percentile(&[], 99.0), 0.0);
    }
}

//! The rotation that takes one unit vector to another (the paper's `R`, from `n` to `n'`).

use glam::DVec3;

/// Apply to `v` the minimal rotation taking unit `from` to unit `to` (Rodrigues).
/// When `to ≈ −from` the half turn is about an axis orthogonal to `from`.
#[inline]
pub fn rotate_between(from: DVec3, to: DVec3, v: DVec3) -> DVec3 {
    let c = from.dot(to);
    if c < -1.0 + 1e-12 {
        let axis = from.any_orthonormal_vector();
        return axis * (2.0 * axis.dot(v)) - v;
    }
    let k = from.cross(to);
    v * c + k.cross(v) + k * (k.dot(v) / (1.0 + c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_from_to_to_and_keeps_length() {
        let a = DVec3::new(0.3, -0.5, 0.8).normalize();
        let b = DVec3::new(-0.9, 0.1, 0.2).normalize();
        assert!((rotate_between(a, b, a) - b).length() < 1e-14);
        let v = DVec3::new(1.0, 2.0, 3.0);
        assert!((rotate_between(a, b, v).length() - v.length()).abs() < 1e-12);
        assert!((rotate_between(a, -a, a) + a).length() < 1e-12);
        assert!((rotate_between(a, a, v) - v).length() < 1e-14);
    }
}

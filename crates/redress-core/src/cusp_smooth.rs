//! Cusp smoothing: Laplacian steps on the vertices of garment edges folded far beyond their
//! rest dihedral angle, each step held back where it would stretch an edge.
//!
//! Adjustment, recovery and the drape leave a few sharp folds (cusps) where the pose
//! pinches the garment; the relaxation's bending term only bounds each vertex's Laplacian,
//! and a plain Laplacian pass over the whole garment stretches it (measured in
//! [`CuspModel`]). Here only the four vertices of the two triangles at a cusp move, a share
//! of the way to their neighbours' mean, and a vertex's step is halved (then dropped) while
//! it would take an edge at it beyond both its stretch before the step and
//! [`STRETCH_ALLOWED`].

use crate::mesh::{edge_triangles, face_normal, vertex_edge_rows};
use crate::position_adjust::Springs;
use glam::DVec3;

/// Growth of the dihedral angle over rest (radians) that marks a cusp: 40°, a little
/// under the 45° the cusp measure counts, so folds about to count are smoothed too.
pub const CUSP_ANGLE: f64 = 40.0 * std::f64::consts::PI / 180.0;
/// Share of the way to the neighbours' mean a marked vertex moves per step.
pub const STEP: f64 = 0.3;
/// Stretch a step may take an edge to when it was below it (above, no further); see
/// [`CuspModel`] for the measured choice.
pub const STRETCH_ALLOWED: f64 = 0.05;
/// Halvings of a step before it is dropped.
const HALVINGS: usize = 4;

/// The garment's interior edges and the vertex-to-spring rows, built once per binding.
///
/// Measured on the 20 shared cases, each followed by the closing recovery (a numpy
/// prototype first, then this, `bench/figures.py`): uniform Laplacian steps on the cusp
/// vertices without the stretch guard took the cusp mean 1.33% → 0.82% but the stretch
/// p99 mean 0.157 → 0.167 (the p99 ≤ 10% cases 6 → 3); steps along the vertex normal
/// only left cusps (1.05%) and took edges through the body. Kept (the rest fit settled
/// without it): 6 steps of 0.3 at 40° with [`STRETCH_ALLOWED`] 5%, cusp mean 1.33% →
/// 0.81%, cases ≤ 1% 10 → 12, stretch p99 mean 0.157 → 0.157 (≤ 10%: 6 → 6), crossing
/// edges 2 → 2 in all (with the clearance 1e-5 m larger 4 → 2, measured before the
/// guard's last-round fix). A looser guard smooths more and stretches more: 10% with 4 steps, cusp
/// 0.75% (13 cases) but p99 0.160 (≤ 10%: 4); 7%, 4 steps: 0.80%, p99 0.157, 3 crossing;
/// no slack (0%): 1.02%, 11 cases.
#[derive(Debug, Clone)]
pub struct CuspModel {
    /// Per interior edge, its two triangles `(p, 2)`.
    pairs: Vec<[u32; 2]>,
    /// Per interior edge, the cosine of its rest dihedral angle (between the two triangles'
    /// normals) plus [`CUSP_ANGLE`] (−2 where that passes π: no fold can grow that much),
    /// so that marking needs no `acos`.
    cusp_cos: Vec<f64>,
    /// Triangles `(m, 3)`.
    faces: Vec<[u32; 3]>,
    /// Rows: vertex `v`'s `(neighbour, spring)` pairs are `rows[offsets[v]..offsets[v + 1]]`.
    offsets: Vec<u32>,
    rows: Vec<(u32, u32)>,
}

/// Angle between two unit normals, radians (`None` if either is degenerate).
fn angle(a: DVec3, b: DVec3) -> Option<f64> {
    (a != DVec3::ZERO && b != DVec3::ZERO).then(|| a.dot(b).clamp(-1.0, 1.0).acos())
}

impl CuspModel {
    /// Build for a garment of triangles `faces` `(m, 3)` whose springs `springs` are its
    /// unique edges, with rest positions `rest` `(n, 3)` (the repaired rest garment, what
    /// the cusp measure compares against).
    pub fn new(rest: &[DVec3], faces: &[[u32; 3]], springs: &Springs) -> Self {
        let n = rest.len();
        let normals: Vec<DVec3> = faces.iter().map(|f| face_normal(rest, f)).collect();
        let mut pairs = Vec::new();
        let mut rest_angle = Vec::new();
        for tris in edge_triangles(faces, &springs.edges) {
            if let [(t0, _), (t1, _)] = tris[..] {
                if let Some(a) = angle(normals[t0 as usize], normals[t1 as usize]) {
                    pairs.push([t0, t1]);
                    rest_angle.push(a);
                }
            }
        }
        let (offsets, rows) = vertex_edge_rows(n, &springs.edges);
        let cusp_cos = rest_angle
            .iter()
            .map(|&a| {
                let b = a + CUSP_ANGLE;
                if b < std::f64::consts::PI {
                    b.cos()
                } else {
                    -2.0
                }
            })
            .collect();
        Self {
            pairs,
            cusp_cos,
            faces: faces.to_vec(),
            offsets,
            rows,
        }
    }

    /// Free vertices (not `pinned` `(n,)`) of the triangles at every interior edge of `x`
    /// `(n, 3)` whose dihedral angle exceeds its rest angle by more than [`CUSP_ANGLE`].
    pub fn cusp_vertices(&self, x: &[DVec3], pinned: &[bool]) -> Vec<usize> {
        let normals: Vec<DVec3> = self.faces.iter().map(|f| face_normal(x, f)).collect();
        let mut mark = vec![false; x.len()];
        for (p, &c) in self.pairs.iter().zip(&self.cusp_cos) {
            let (a, b) = (normals[p[0] as usize], normals[p[1] as usize]);
            // Grown past rest + CUSP_ANGLE: the normals' angle above it, its cosine below.
            let grown = a != DVec3::ZERO && b != DVec3::ZERO && a.dot(b) < c;
            if grown {
                for &t in p {
                    for v in self.faces[t as usize] {
                        mark[v as usize] = true;
                    }
                }
            }
        }
        (0..x.len()).filter(|&v| mark[v] && !pinned[v]).collect()
    }

    /// Up to `steps` smoothing steps on `x` `(n, 3)`, springs `springs` giving the rest
    /// lengths the stretch guard uses. Returns the vertex moves made, all steps together.
    pub fn smooth(
        &self,
        x: &mut [DVec3],
        springs: &Springs,
        pinned: &[bool],
        steps: usize,
        outside: impl Fn(usize, DVec3) -> bool,
    ) -> usize {
        let mut moves = 0;
        for _ in 0..steps {
            let marked = self.cusp_vertices(x, pinned);
            if marked.is_empty() {
                break;
            }
            let step: Vec<DVec3> = marked
                .iter()
                .map(|&v| {
                    let row = &self.rows[self.offsets[v] as usize..self.offsets[v + 1] as usize];
                    let mean = row.iter().map(|&(w, _)| x[w as usize]).sum::<DVec3>()
                        / row.len().max(1) as f64;
                    (mean - x[v]) * STEP
                })
                .collect();
            let mut share = vec![0.0; x.len()];
            let mut delta = vec![DVec3::ZERO; x.len()];
            for (&v, &d) in marked.iter().zip(&step) {
                share[v] = 1.0;
                delta[v] = d;
            }
            self.hold_back(x, springs, &marked, &delta, &mut share);
            for &v in &marked {
                if share[v] <= 0.0 {
                    continue;
                }
                let p = x[v] + delta[v] * share[v];
                if outside(v, p) {
                    x[v] = p;
                    moves += 1;
                }
            }
        }
        moves
    }

    /// Halve the `share` of a marked vertex's step `delta` while an edge at it would end
    /// beyond both its stretch now and [`STRETCH_ALLOWED`]; drop it after [`HALVINGS`].
    /// An edge is bad only through an end still moving, so the loop ends.
    fn hold_back(
        &self,
        x: &[DVec3],
        springs: &Springs,
        marked: &[usize],
        delta: &[DVec3],
        share: &mut [f64],
    ) {
        let stretch = |a: DVec3, b: DVec3, l0: f64| (b - a).length() / l0 - 1.0;
        // After HALVINGS rounds a bad vertex's step is dropped, until none is bad: dropping
        // one end's step can leave the other end's too long. Each round cuts a step, so
        // this ends once every step left is safe (at worst all dropped).
        let mut round = 0;
        loop {
            let mut bad = Vec::new();
            for &v in marked {
                let row = &self.rows[self.offsets[v] as usize..self.offsets[v + 1] as usize];
                for &(w, k) in row {
                    let (w, l0) = (w as usize, springs.rest[k as usize]);
                    if l0 <= 0.0 {
                        continue;
                    }
                    let before = stretch(x[v], x[w], l0);
                    let after = stretch(x[v] + delta[v] * share[v], x[w] + delta[w] * share[w], l0);
                    if after > before.max(STRETCH_ALLOWED) + 1e-12 {
                        bad.extend([v, w].into_iter().filter(|&u| share[u] > 0.0));
                    }
                }
            }
            if bad.is_empty() {
                return;
            }
            bad.sort_unstable();
            bad.dedup();
            for v in bad {
                share[v] = if round >= HALVINGS {
                    0.0
                } else {
                    share[v] * 0.5
                };
            }
            round += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{edge_lengths, unique_edges};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A flat `nx × ny` grid of 1 cm squares, two triangles each.
    fn grid(nx: usize, ny: usize) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let h = 0.01;
        let x = (0..=ny)
            .flat_map(|j| (0..=nx).map(move |i| DVec3::new(i as f64 * h, j as f64 * h, 0.0)))
            .collect();
        let id = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
        let faces = (0..ny)
            .flat_map(|j| {
                (0..nx).flat_map(move |i| {
                    [
                        [id(i, j), id(i + 1, j), id(i + 1, j + 1)],
                        [id(i, j), id(i + 1, j + 1), id(i, j + 1)],
                    ]
                })
            })
            .collect();
        (x, faces)
    }

    fn setup() -> (Vec<DVec3>, Vec<[u32; 3]>, Springs, CuspModel) {
        let (rest, faces) = grid(8, 8);
        let edges = unique_edges(&faces);
        let springs = Springs {
            rest: edge_lengths(&rest, &edges),
            edges,
        };
        let model = CuspModel::new(&rest, &faces, &springs);
        (rest, faces, springs, model)
    }

    /// Largest dihedral angle growth over the flat rest sheet.
    fn max_growth(model: &CuspModel, x: &[DVec3]) -> f64 {
        let normals: Vec<DVec3> = model.faces.iter().map(|f| face_normal(x, f)).collect();
        model
            .pairs
            .iter()
            .filter_map(|p| angle(normals[p[0] as usize], normals[p[1] as usize]))
            .fold(0.0, f64::max)
    }

    #[test]
    fn a_spike_is_found_and_flattened_without_stretching_past_the_guard() {
        let (rest, _, springs, model) = setup();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..20 {
            // Random spikes (cusps) on an otherwise flat sheet.
            let mut x = rest.clone();
            for _ in 0..3 {
                let v = rng.gen_range(0..x.len());
                x[v].z += rng.gen_range(0.005..0.015);
            }
            let pinned = vec![false; x.len()];
            let before_growth = max_growth(&model, &x);
            assert!(before_growth > CUSP_ANGLE);
            assert!(!model.cusp_vertices(&x, &pinned).is_empty());
            let before = x.clone();
            let moves = model.smooth(&mut x, &springs, &pinned, 4, |_, _| true);
            assert!(moves > 0);
            assert!(max_growth(&model, &x) < before_growth);
            for (e, &l0) in springs.edges.iter().zip(&springs.rest) {
                let s = |y: &[DVec3]| (y[e[1] as usize] - y[e[0] as usize]).length() / l0 - 1.0;
                assert!(s(&x) <= s(&before).max(STRETCH_ALLOWED) + 1e-9);
            }
        }
    }

    #[test]
    fn a_flat_sheet_has_no_cusp_and_does_not_move() {
        let (rest, _, springs, model) = setup();
        let mut x = rest.clone();
        let pinned = vec![false; x.len()];
        assert!(model.cusp_vertices(&x, &pinned).is_empty());
        assert_eq!(model.smooth(&mut x, &springs, &pinned, 4, |_, _| true), 0);
        assert_eq!(x, rest);
    }

    #[test]
    fn vetoed_and_pinned_vertices_stay() {
        let (rest, _, springs, model) = setup();
        let mut x = rest.clone();
        x[40].z += 0.01;
        let spiked = x.clone();
        let free = vec![false; x.len()];
        assert_eq!(model.smooth(&mut x, &springs, &free, 4, |_, _| false), 0);
        assert_eq!(x, spiked);
        let pinned = vec![true; x.len()];
        assert_eq!(model.smooth(&mut x, &springs, &pinned, 4, |_, _| true), 0);
        assert_eq!(x, spiked);
    }
}

//! Untangle: garment triangles that conforming turned over (their normal now points the
//! other way relative to the body than at rest) are the cusps a person sees first. Their
//! corners are moved to the mean of their neighbours until the triangles face the right
//! way again — a local Laplacian step that leaves the rest of the garment alone.

use crate::bind::Anchor;
use crate::mesh::face_normal;
use crate::surface::Surface;
use glam::DVec3;

/// Per face, the side of the body it faces at rest: `+1` outward, `−1` inward (linings),
/// `0` when it is edge-on to the body (never judged).
pub fn facing(x: &[DVec3], faces: &[[u32; 3]], normals: &[DVec3]) -> Vec<i8> {
    faces
        .iter()
        .map(|f| {
            let n = face_normal(x, f);
            let r = (normals[f[0] as usize] + normals[f[1] as usize] + normals[f[2] as usize])
                .normalize_or_zero();
            let c = n.dot(r);
            if c > 0.3 {
                1
            } else if c < -0.3 {
                -1
            } else {
                0
            }
        })
        .collect()
}

/// The smooth body normal at every anchor on `body` `(n, 3)`.
pub fn anchor_normals(body: &Surface, anchors: &[Anchor]) -> Vec<DVec3> {
    anchors
        .iter()
        .map(|a| body.smooth_normal(a.tri, a.bary))
        .collect()
}

/// Move the corners of overturned faces towards their neighbours' mean, at most
/// `iterations` times; pinned vertices stay. Returns the faces still overturned.
#[allow(clippy::too_many_arguments)]
pub fn untangle(
    x: &mut [DVec3],
    faces: &[[u32; 3]],
    rest_facing: &[i8],
    normals: &[DVec3],
    adjacency: &(Vec<u32>, Vec<u32>),
    pinned: &[bool],
    iterations: usize,
) -> usize {
    let (off, nb) = adjacency;
    let overturned = |x: &[DVec3], t: usize| {
        let f = &faces[t];
        let s = rest_facing[t];
        if s == 0 {
            return false;
        }
        let r = normals[f[0] as usize] + normals[f[1] as usize] + normals[f[2] as usize];
        face_normal(x, f).dot(r) * f64::from(s) < 0.0
    };
    let mut left = 0;
    for _ in 0..iterations {
        let mut mark = vec![false; x.len()];
        left = 0;
        for (t, f) in faces.iter().enumerate() {
            if overturned(x, t) {
                left += 1;
                for &v in f {
                    mark[v as usize] = true;
                }
            }
        }
        if left == 0 {
            break;
        }
        let moved: Vec<(usize, DVec3)> = (0..x.len())
            .filter(|&i| mark[i] && !pinned[i])
            .filter_map(|i| {
                let r = &nb[off[i] as usize..off[i + 1] as usize];
                (!r.is_empty()).then(|| {
                    (
                        i,
                        r.iter().map(|&j| x[j as usize]).sum::<DVec3>() / r.len() as f64,
                    )
                })
            })
            .collect();
        for (i, p) in moved {
            x[i] = p;
        }
    }
    left
}

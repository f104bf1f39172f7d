//! A coarse stand-in for a large garment: the garment simplified by quadric edge collapse
//! (meshoptimizer), on which the whole dress runs before the garment is wrapped onto it
//! ([`crate::wrap`]).
//!
//! meshoptimizer's simplifier is the one game engines and glTF tools use; its output
//! refers to the garment's own vertices, so every proxy vertex is a garment vertex.

use crate::error::{Error, Result};
use crate::mesh::TriMesh;
use glam::DVec3;
use meshopt::{SimplifyOptions, VertexDataAdapter};

/// The proxy of a garment.
#[derive(Debug, Clone)]
pub struct ProxyMesh {
    /// Garment vertex of each proxy vertex `(p,)`.
    pub vertices: Vec<u32>,
    /// The proxy at the garment's positions as given: `positions` `(p, 3)` metres, `faces`
    /// `(q, 3)` indices into them.
    pub mesh: TriMesh,
}

/// Simplify `garment` to about `target` vertices: triangles about twice as many, as regular
/// as the simplifier makes them, open borders (hems, cuffs, necklines) kept as borders.
/// Degenerate triangles the collapses leave are dropped. Errors when what is left is not a
/// usable mesh (fewer than 4 triangles).
pub fn proxy_mesh(garment: &TriMesh, target: usize) -> Result<ProxyMesh> {
    let positions: Vec<[f32; 3]> = garment
        .positions
        .iter()
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect();
    let indices: Vec<u32> = garment.faces.iter().flatten().copied().collect();
    let bytes: &[u8] = bytemuck_f32(&positions);
    let adapter = VertexDataAdapter::new(bytes, 12, 0)
        .map_err(|e| Error::InvalidMesh(format!("garment cannot be simplified: {e}")))?;
    // Triangles ≈ 2 × vertices on a surface; the error bound is left loose (the target
    // count decides), relative to the garment's extent.
    let kept = meshopt::simplify(
        &indices,
        &adapter,
        (2 * target * 3).min(indices.len()),
        1.0,
        SimplifyOptions::Regularize,
        None,
    );
    let mut map = vec![u32::MAX; garment.positions.len()];
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for t in kept.chunks_exact(3) {
        let [a, b, c] = [t[0], t[1], t[2]].map(|i| garment.positions[i as usize]);
        if !non_degenerate(a, b, c) || t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            continue;
        }
        let f = [t[0], t[1], t[2]].map(|i| {
            let m = &mut map[i as usize];
            if *m == u32::MAX {
                *m = vertices.len() as u32;
                vertices.push(i);
            }
            *m
        });
        faces.push(f);
    }
    if faces.len() < 4 {
        return Err(Error::InvalidMesh(format!(
            "garment simplified to {} triangles: too few for a proxy",
            faces.len()
        )));
    }
    let positions = vertices
        .iter()
        .map(|&i| garment.positions[i as usize])
        .collect();
    Ok(ProxyMesh {
        vertices,
        mesh: TriMesh { positions, faces },
    })
}

/// The check [`crate::mesh::validate`] makes of a triangle's area.
fn non_degenerate(a: DVec3, b: DVec3, c: DVec3) -> bool {
    let area2 = (b - a).cross(c - a).length();
    let scale = (b - a).length_squared().max((c - a).length_squared());
    area2 > 1e-12 * scale
}

/// The bytes of `(n, 3)` f32 points, as the simplifier's vertex adapter reads them.
fn bytemuck_f32(p: &[[f32; 3]]) -> &[u8] {
    // SAFETY: `[f32; 3]` has no padding and any byte pattern is a valid u8; the slice
    // covers exactly the points' memory and lives as long as `p`.
    unsafe { std::slice::from_raw_parts(p.as_ptr().cast::<u8>(), std::mem::size_of_val(p)) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `k × k` grid of unit quads, two triangles each, bent into a half cylinder.
    fn sheet(k: usize) -> TriMesh {
        let mut positions = Vec::new();
        for i in 0..=k {
            for j in 0..=k {
                let a = std::f64::consts::PI * i as f64 / k as f64;
                positions.push(DVec3::new(a.cos(), a.sin(), j as f64 / k as f64 * 2.0));
            }
        }
        let id = |i: usize, j: usize| (i * (k + 1) + j) as u32;
        let mut faces = Vec::new();
        for i in 0..k {
            for j in 0..k {
                faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        TriMesh { positions, faces }
    }

    #[test]
    fn proxy_is_a_subset_of_the_garment_near_the_target_size() {
        let g = sheet(60);
        let p = proxy_mesh(&g, 300).unwrap();
        let n = p.vertices.len();
        assert!((150..=600).contains(&n), "{n} proxy vertices");
        for (k, &i) in p.vertices.iter().enumerate() {
            assert_eq!(p.mesh.positions[k], g.positions[i as usize]);
        }
        crate::mesh::validate(&p.mesh.positions, &p.mesh.faces, "proxy").unwrap();
        // The border stays a border: the corners of the sheet are kept.
        for corner in [0u32, 60, 60 * 61, 61 * 61 - 1] {
            assert!(p.vertices.contains(&corner), "corner {corner} lost");
        }
    }
}

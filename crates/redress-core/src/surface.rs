//! A body surface ready for queries: mesh, hierarchy and pseudo-normals, refitted per pose.

use crate::bvh::traverse::ClosestHit;
use crate::bvh::Bvh;
use crate::error::{Error, Result};
use crate::mesh::{validate_positions, TriMesh};
use crate::point_triangle::Feature;
use crate::pseudo_normals::{edge_neighbours, PseudoNormals};
use glam::DVec3;

/// The closest body point to a query point, with the sign of the side the query is on.
#[derive(Debug, Clone, Copy)]
pub struct SignedHit {
    /// The closest point and where it lies.
    pub hit: ClosestHit,
    /// Signed distance, metres: negative inside the body.
    pub distance: f64,
    /// The pseudo-normal of the closest feature (outward, unit).
    pub normal: DVec3,
    /// Which surface of a [`crate::collider::Colliders`] it is on (0 = the body).
    pub surface: u32,
}

/// A closed body mesh with everything needed for signed closest-point queries.
#[derive(Debug, Clone)]
pub struct Surface {
    /// The mesh in its current pose.
    pub mesh: TriMesh,
    /// Hierarchy over its triangles.
    pub bvh: Bvh,
    /// Normals for the current pose.
    pub normals: PseudoNormals,
    neighbours: Vec<[u32; 3]>,
    border: Vec<bool>,
}

impl Surface {
    /// Build the hierarchy and normals for `mesh`.
    pub fn new(mesh: TriMesh) -> Self {
        let neighbours = edge_neighbours(&mesh.faces);
        let bvh = Bvh::build(&mesh);
        let normals = PseudoNormals::new(&mesh);
        let mut border = vec![false; mesh.positions.len()];
        for (f, o) in mesh.faces.iter().zip(&neighbours) {
            for k in 0..3 {
                if o[k] == u32::MAX {
                    border[f[k] as usize] = true;
                    border[f[(k + 1) % 3] as usize] = true;
                }
            }
        }
        Self {
            mesh,
            bvh,
            normals,
            neighbours,
            border,
        }
    }

    /// Move to a new pose of the same topology: refit the boxes, recompute the normals.
    pub fn set_positions(&mut self, positions: &[DVec3], what: &str) -> Result<()> {
        if positions.len() != self.mesh.positions.len() {
            return Err(Error::Mismatch(format!(
                "{what} has {} vertices but the rest body has {}",
                positions.len(),
                self.mesh.positions.len()
            )));
        }
        validate_positions(positions, what)?;
        self.mesh.positions.copy_from_slice(positions);
        self.bvh.refit(&self.mesh);
        self.normals.update(&self.mesh);
        Ok(())
    }

    /// Signed closest point to `p`; `hint` is a likely triangle (see [`Bvh::closest_point`]).
    #[inline]
    pub fn signed_closest(&self, p: DVec3, hint: Option<u32>) -> SignedHit {
        let hit = self.bvh.closest_point(&self.mesh, p, hint);
        let t = hit.tri as usize;
        if t >= self.mesh.faces.len() {
            // No triangle is closer than infinity to a non-finite point: no side either
            // (a diverged solve; the dress refuses its result).
            return SignedHit {
                hit,
                distance: f64::NAN,
                normal: DVec3::ZERO,
                surface: 0,
            };
        }
        let normal = match hit.feature {
            Feature::Face => self.normals.face[t],
            Feature::Edge(k) => self.normals.edge(t, k as usize, &self.neighbours),
            Feature::Vertex(k) => self.normals.vertex[self.mesh.faces[t][k as usize] as usize],
        };
        let d = hit.sq_dist.sqrt();
        let side = (p - hit.point).dot(normal);
        SignedHit {
            hit,
            distance: if side < 0.0 { -d } else { d },
            normal,
            surface: 0,
        }
    }

    /// Whether the closest feature of `hit` lies on the mesh border (an open edge or one
    /// of its vertices), where the side of an open surface is not defined.
    #[inline]
    pub fn on_border(&self, hit: &ClosestHit) -> bool {
        let t = hit.tri as usize;
        match hit.feature {
            Feature::Face => false,
            Feature::Edge(k) => self.neighbours[t][k as usize] == u32::MAX,
            Feature::Vertex(k) => self.border[self.mesh.faces[t][k as usize] as usize],
        }
    }

    /// The smooth normal at barycentric `bary` of triangle `tri`: interpolated vertex normals.
    #[inline]
    pub fn smooth_normal(&self, tri: u32, bary: [f64; 3]) -> DVec3 {
        let f = self.mesh.faces[tri as usize];
        let n = self.normals.vertex[f[0] as usize] * bary[0]
            + self.normals.vertex[f[1] as usize] * bary[1]
            + self.normals.vertex[f[2] as usize] * bary[2];
        n.try_normalize().unwrap_or(self.normals.face[tri as usize])
    }

    /// The point at barycentric `bary` of triangle `tri`.
    #[inline]
    pub fn point_at(&self, tri: u32, bary: [f64; 3]) -> DVec3 {
        let [a, b, c] = self.mesh.corners(tri as usize);
        a * bary[0] + b * bary[1] + c * bary[2]
    }

    /// A unit tangent of triangle `tri` orthogonal to `n`: its first edge projected.
    #[inline]
    pub fn tangent(&self, tri: u32, n: DVec3) -> DVec3 {
        let [a, b, c] = self.mesh.corners(tri as usize);
        let e = b - a;
        let t = e - n * n.dot(e);
        t.try_normalize().unwrap_or_else(|| {
            let e = c - a;
            (e - n * n.dot(e))
                .try_normalize()
                .unwrap_or_else(|| n.any_orthonormal_vector())
        })
    }
}

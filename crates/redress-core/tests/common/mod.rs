//! Shared fixtures: procedural meshes and seeded random points.
#![allow(dead_code)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use redress_core::{DVec3, TriMesh};

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A closed UV sphere of radius `r` around `c`, outward winding.
pub fn sphere(c: DVec3, r: f64, rings: usize, segs: usize) -> TriMesh {
    let mut v = vec![c + DVec3::new(0.0, r, 0.0)];
    for i in 1..rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segs {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / segs as f64;
            v.push(
                c + DVec3::new(
                    r * th.sin() * ph.cos(),
                    r * th.cos(),
                    -r * th.sin() * ph.sin(),
                ),
            );
        }
    }
    v.push(c + DVec3::new(0.0, -r, 0.0));
    let bottom = (v.len() - 1) as u32;
    let ring = |i: usize, j: usize| (1 + (i - 1) * segs + j % segs) as u32;
    let mut f = Vec::new();
    for j in 0..segs {
        f.push([0, ring(1, j), ring(1, j + 1)]);
        f.push([bottom, ring(rings - 1, j + 1), ring(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segs {
            let (a, b, cc, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j),
                ring(i + 1, j + 1),
            );
            f.push([a, cc, d]);
            f.push([a, d, b]);
        }
    }
    TriMesh::new(v, f, "sphere").expect("valid sphere")
}

/// A closed tube of radius `r` bent by `angle` radians around a circle of radius `bend`,
/// capped at both ends.
pub fn bent_tube(r: f64, bend: f64, angle: f64, rings: usize, segs: usize) -> TriMesh {
    let centre = |t: f64| {
        DVec3::new(
            bend * (1.0 - (angle * t).cos()),
            bend * (angle * t).sin(),
            0.0,
        )
    };
    let frame = |t: f64| {
        let tang = DVec3::new((angle * t).sin(), (angle * t).cos(), 0.0);
        let n1 = DVec3::new((angle * t).cos(), -(angle * t).sin(), 0.0);
        let n2 = tang.cross(n1);
        (n1, n2)
    };
    let mut v = Vec::new();
    for i in 0..=rings {
        let t = i as f64 / rings as f64;
        let (n1, n2) = frame(t);
        for j in 0..segs {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / segs as f64;
            v.push(centre(t) + (n1 * ph.cos() + n2 * ph.sin()) * r);
        }
    }
    v.push(centre(0.0));
    v.push(centre(1.0));
    let (c0, c1) = ((v.len() - 2) as u32, (v.len() - 1) as u32);
    let id = |i: usize, j: usize| (i * segs + j % segs) as u32;
    let mut f = Vec::new();
    for i in 0..rings {
        for j in 0..segs {
            let (a, b, c, d) = (id(i, j), id(i, j + 1), id(i + 1, j), id(i + 1, j + 1));
            f.push([a, b, d]);
            f.push([a, d, c]);
        }
    }
    for j in 0..segs {
        f.push([c0, id(0, j + 1), id(0, j)]);
        f.push([c1, id(rings, j), id(rings, j + 1)]);
    }
    let mut m = TriMesh::new(v, f, "tube").expect("valid tube");
    // Orient outward: flip if the signed volume is negative.
    let vol: f64 = (0..m.faces.len())
        .map(|t| {
            let [a, b, c] = m.corners(t);
            a.dot(b.cross(c))
        })
        .sum();
    if vol < 0.0 {
        for f in &mut m.faces {
            f.swap(1, 2);
        }
    }
    m
}

/// A random triangle soup of `m` triangles in the unit cube.
pub fn soup(seed: u64, m: usize) -> TriMesh {
    let mut g = rng(seed);
    let mut v = Vec::new();
    let mut f = Vec::new();
    for t in 0..m {
        let c = DVec3::new(g.gen(), g.gen(), g.gen());
        for _ in 0..3 {
            v.push(
                c + DVec3::new(
                    g.gen_range(-0.1..0.1),
                    g.gen_range(-0.1..0.1),
                    g.gen_range(-0.1..0.1),
                ),
            );
        }
        f.push([3 * t as u32, 3 * t as u32 + 1, 3 * t as u32 + 2]);
    }
    TriMesh::new(v, f, "soup").expect("valid soup")
}

pub fn random_points(seed: u64, n: usize, lo: f64, hi: f64) -> Vec<DVec3> {
    let mut g = rng(seed);
    (0..n)
        .map(|_| {
            DVec3::new(
                g.gen_range(lo..hi),
                g.gen_range(lo..hi),
                g.gen_range(lo..hi),
            )
        })
        .collect()
}

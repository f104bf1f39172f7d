//! Criterion benches of the core's hot loops on procedural meshes (no files read):
//! BVH build, closest-point queries, position adjustment and one implicit drape step.
//!
//! Run: `cargo bench -p redress-core --bench hot_loops`.

use criterion::{black_box, criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use redress_core::bvh::Bvh;
use redress_core::drape::{drape, DrapeModel, DrapeOptions};
use redress_core::mesh::{edge_lengths, unique_edges, TriMesh};
use redress_core::position_adjust::{position_adjust, AdjustOptions, Springs};
use redress_core::surface::Surface;

/// A closed UV sphere of radius `r` centred at `c`: `rings` latitude bands, `segments`
/// longitudes, poles as single vertices, counter-clockwise seen from outside.
fn uv_sphere(r: f64, c: DVec3, rings: usize, segments: usize) -> TriMesh {
    let mut p = vec![c + DVec3::new(0.0, r, 0.0)];
    for i in 1..rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segments {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
            p.push(c + r * DVec3::new(th.sin() * ph.cos(), th.cos(), -th.sin() * ph.sin()));
        }
    }
    p.push(c - DVec3::new(0.0, r, 0.0));
    let s = segments as u32;
    let ring = |i: usize, j: u32| 1 + (i as u32) * s + (j % s);
    let south = p.len() as u32 - 1;
    let mut f = Vec::new();
    for j in 0..s {
        f.push([0, ring(0, j), ring(0, j + 1)]);
    }
    for i in 0..rings - 2 {
        for j in 0..s {
            let (a, b, cc, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j + 1),
                ring(i + 1, j),
            );
            f.push([a, d, cc]);
            f.push([a, cc, b]);
        }
    }
    for j in 0..s {
        f.push([south, ring(rings - 2, j + 1), ring(rings - 2, j)]);
    }
    TriMesh::new(p, f, "sphere").expect("valid sphere")
}

/// An open cylinder (a sleeve) of radius `r`, height `h` around the Y axis.
fn cylinder(r: f64, h: f64, rows: usize, segments: usize) -> TriMesh {
    let mut p = Vec::new();
    for i in 0..=rows {
        let y = -0.5 * h + h * i as f64 / rows as f64;
        for j in 0..segments {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
            p.push(DVec3::new(r * ph.cos(), y, -r * ph.sin()));
        }
    }
    let s = segments as u32;
    let at = |i: usize, j: u32| (i as u32) * s + (j % s);
    let mut f = Vec::new();
    for i in 0..rows {
        for j in 0..s {
            f.push([at(i, j), at(i, j + 1), at(i + 1, j + 1)]);
            f.push([at(i, j), at(i + 1, j + 1), at(i + 1, j)]);
        }
    }
    TriMesh::new(p, f, "cylinder").expect("valid cylinder")
}

/// Sizes (rings, segments) giving about 3k, 27k and 100k triangles.
const SPHERES: [(usize, usize); 3] = [(40, 38), (116, 116), (224, 224)];

fn bench_build(c: &mut Criterion) {
    let mut g = c.benchmark_group("bvh_build");
    for &(rings, segs) in &SPHERES {
        let mesh = uv_sphere(0.3, DVec3::ZERO, rings, segs);
        g.bench_with_input(
            BenchmarkId::from_parameter(mesh.faces.len()),
            &mesh,
            |b, m| b.iter(|| black_box(Bvh::build(m))),
        );
    }
    g.finish();
}

fn bench_closest(c: &mut Criterion) {
    let mut g = c.benchmark_group("closest_point_1k");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for &(rings, segs) in &SPHERES {
        let mesh = uv_sphere(0.3, DVec3::ZERO, rings, segs);
        let bvh = Bvh::build(&mesh);
        // Points 0..2 cm off the surface, as garment vertices are.
        let pts: Vec<DVec3> = (0..1000)
            .map(|_| {
                let d = DVec3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                );
                d.normalize_or(DVec3::X) * (0.3 + rng.gen_range(-0.02..0.02))
            })
            .collect();
        let hints: Vec<u32> = pts
            .iter()
            .map(|&p| bvh.closest_point(&mesh, p, None).tri)
            .collect();
        g.bench_function(BenchmarkId::new("no_hint", mesh.faces.len()), |b| {
            b.iter(|| {
                for &p in &pts {
                    black_box(bvh.closest_point(&mesh, p, None));
                }
            })
        });
        g.bench_function(BenchmarkId::new("hint", mesh.faces.len()), |b| {
            b.iter(|| {
                for (&p, &h) in pts.iter().zip(&hints) {
                    black_box(bvh.closest_point(&mesh, p, Some(h)));
                }
            })
        });
    }
    g.finish();
}

/// A sleeve with its rest lengths, and a perturbed copy to adjust.
fn sleeve(rows: usize, segs: usize) -> (TriMesh, Springs, Vec<DVec3>) {
    let m = cylinder(0.06, 0.4, rows, segs);
    let edges = unique_edges(&m.faces);
    let rest = edge_lengths(&m.positions, &edges);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let x: Vec<DVec3> = m
        .positions
        .iter()
        .map(|&p| {
            // Stretch the sleeve 5% lengthwise and jitter by 1 mm.
            let j = DVec3::new(
                rng.gen_range(-1e-3..1e-3),
                rng.gen_range(-1e-3..1e-3),
                rng.gen_range(-1e-3..1e-3),
            );
            DVec3::new(p.x, 1.05 * p.y, p.z) + j
        })
        .collect();
    (m, Springs { edges, rest }, x)
}

fn bench_adjust(c: &mut Criterion) {
    let mut g = c.benchmark_group("position_adjust");
    for &(rows, segs) in &[(30usize, 60usize), (100, 100)] {
        let (m, springs, x0) = sleeve(rows, segs);
        let weight = vec![1.0; m.positions.len()];
        for passes in [3usize, 40] {
            let opt = AdjustOptions {
                max_passes: passes,
                tolerance: 0.0,
                ..AdjustOptions::default()
            };
            let id = BenchmarkId::new(format!("{passes}_passes"), m.positions.len());
            g.bench_function(id, |b| {
                b.iter_batched_ref(
                    || x0.clone(),
                    |x| black_box(position_adjust(x, &springs, &weight, &opt)),
                    BatchSize::SmallInput,
                )
            });
        }
    }
    g.finish();
}

fn bench_drape_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("drape_one_step");
    // A sleeve 5 mm outside a body cylinder made of a closed sphere-capped tube: use a sphere
    // body of radius 0.3 and a spherical garment shell 5 mm outside it.
    let body = Surface::new(uv_sphere(0.3, DVec3::ZERO, 116, 116));
    for &(rings, segs) in &[(40usize, 38usize), (116, 116)] {
        let garment = uv_sphere(0.305, DVec3::ZERO, rings, segs);
        let edges = unique_edges(&garment.faces);
        let rest = edge_lengths(&garment.positions, &edges);
        let springs = Springs { edges, rest };
        let model0 = DrapeModel::new(&garment.positions, &garment.faces, &springs);
        let n = garment.positions.len();
        let hints0: Vec<u32> = garment
            .positions
            .iter()
            .map(|&p| body.bvh.closest_point(&body.mesh, p, None).tri)
            .collect();
        // Pin the top ring so the shell hangs.
        let pinned: Vec<bool> = garment.positions.iter().map(|p| p.y > 0.29).collect();
        let opt = DrapeOptions {
            steps: 1,
            ..DrapeOptions::woven()
        };
        g.bench_function(BenchmarkId::from_parameter(garment.faces.len()), |b| {
            b.iter_batched_ref(
                || {
                    (
                        model0.clone(),
                        garment.positions.clone(),
                        vec![DVec3::ZERO; n],
                        hints0.clone(),
                    )
                },
                |(model, x, v, hints)| {
                    black_box(drape(model, &body, x, v, hints, &pinned, 0.002, 0.01, &opt))
                },
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    bench_build,
    bench_closest,
    bench_adjust,
    bench_drape_step
);
criterion_main!(benches);

//! redress-core: dress a garment fitted on a body at rest onto the same body in another pose.
//!
//! The pipeline follows Zhong, "Fast Virtual Garment Dressing on Posed Human Model" (2008):
//! [`bind`] (rest repair + distance map) → [`conform`] → [`position_adjust`] ⇄
//! [`recover`] → [`drape`] → [`strain_relax`]. A garment above
//! [`bind::BindOptions::proxy_above`] vertices is dressed through a simplified proxy
//! ([`proxy_mesh`]) and wrapped onto it ([`wrap`], [`dress_proxy`]). Every length is in metres; arrays of points are `(n, 3)`
//! as `Vec<DVec3>`; triangles are `(m, 3)` 0-based vertex indices, counter-clockwise seen
//! from outside.
#![warn(missing_docs)]

pub mod bind;
pub mod bvh;
pub mod collider;
pub mod conform;
pub mod crossing_repair;
pub mod cusp_smooth;
pub mod drape;
pub mod dress;
pub mod dress_batch;
pub mod dress_proxy;
pub mod error;
pub mod layer_yield;
pub mod mesh;
pub mod pcg;
pub mod point_triangle;
pub mod position_adjust;
pub mod proxy_mesh;
pub mod pseudo_normals;
pub mod recover;
pub mod rotation;
pub mod search_order;
pub mod strain_relax;
pub mod stretch;
pub mod surface;
pub mod untangle;
pub mod winding_number;
pub mod wrap;
pub mod wrap_mls;

pub use bind::{AnchorRule, BindOptions, Binding};
pub use conform::RotationRule;
pub use drape::DrapeOptions;
pub use dress::{DressOptions, DressOutput, DressReport, DressState, WarmStart};
pub use error::{Error, Result};
pub use glam::DVec3;
pub use mesh::TriMesh;

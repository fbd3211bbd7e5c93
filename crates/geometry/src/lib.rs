//! Static wall geometry for rodflow (DESIGN §2): the one description of channel walls, posts and
//! pore constrictions that both the DEM (sphere–wall contacts) and the fluid solver (solid mask /
//! solid volume fraction) read.
//!
//! Every [`Shape`] splits space into a *free* region (fluid, particles) and a *solid* region.
//! [`Shape::signed_distance`] is positive in the free region and negative in the solid, and
//! [`Shape::sphere_contacts`] lists the surface features (faces, edges, vertices) a sphere touches,
//! each with a stable feature id so contact history can be keyed by `(sphere, wall, feature)`.
//!
//! # Exactness
//!
//! `signed_distance` is the true Euclidean distance to the shape's surface, with sign, for every
//! shape and both [`FreeSide`]s — including concave polygons (the sign comes from a crossing-number
//! point-in-polygon test, the magnitude from the nearest edge) and finite cylinders with their caps
//! and rims. For a prism `P × [z_min, z_max]` the distance uses the product-set identity
//! `dist((a, b), P × I)² = dist(a, P)² + dist(b, I)²` outside and `min(dist to ∂P, dist to ∂I)`
//! inside, both exact. [`Geometry::signed_distance`] (the minimum over walls) is exact in free
//! space; inside a region where several walls' solids overlap it is an upper bound of the true
//! (negative) distance.
//!
//! # Contacts
//!
//! [`Shape::sphere_contacts`] reports the *local minima* of the distance from the sphere centre to
//! the surface that are closer than the radius: a face when the centre projects inside it, an
//! edge or vertex only when the centre lies in its normal cone (so a vertex shared by two edges is
//! reported once, under its own feature id, and never together with the faces it bounds). Faces
//! hidden behind solid material from the centre are not reported. If the centre itself is inside
//! the solid, exactly one contact is reported: the nearest surface point, with `distance < 0` and
//! `normal` pointing from the centre's side out to free space. Feature ids are listed on each
//! [`Shape`] variant. A contact moving from a face onto an edge changes feature id (the tangential
//! history of the DEM restarts there, as with LIGGGHTS mesh walls).
//!
//! ```
//! use geometry::{FreeSide, Geometry, Shape, Wall};
//! use glam::DVec3;
//!
//! // A container box with a solid post standing on its floor.
//! let geo = Geometry {
//!     walls: vec![
//!         Wall::new("box", Shape::Box { min: DVec3::ZERO, max: DVec3::splat(1.0), free: FreeSide::Inside }),
//!         Wall::new(
//!             "post",
//!             Shape::Cylinder {
//!                 start: DVec3::new(0.5, 0.5, 0.0),
//!                 end: DVec3::new(0.5, 0.5, 0.5),
//!                 radius: 0.1,
//!                 free: FreeSide::Outside,
//!             },
//!         ),
//!     ],
//! };
//! geo.validate().unwrap();
//! // 0.2 from the post's side, 0.3 from the floor.
//! let p = DVec3::new(0.8, 0.5, 0.3);
//! assert!((geo.signed_distance(p) - 0.2).abs() < 1e-12);
//! assert!(geo.is_solid(DVec3::new(0.5, 0.5, 0.2)));
//!
//! // A sphere of radius 0.05 in the floor corner touches three faces of the box.
//! let mut contacts = Vec::new();
//! geo.sphere_contacts(DVec3::splat(0.04), 0.05, &mut contacts);
//! assert_eq!(contacts.len(), 3);
//! for (wall, c) in &contacts {
//!     assert_eq!(*wall, 0);
//!     assert!((c.distance - 0.04).abs() < 1e-12);
//! }
//! ```

// Modules from the bottom up, each using only the ones above it: `error`, `polygon`, `shape`
// (plain data) | `validate`, `boxes`, `cylinder`, `prism` | `query` | `walls` | `channel`.
mod boxes;
mod channel;
mod cylinder;
mod error;
mod polygon;
mod prism;
mod query;
mod shape;
mod validate;
mod walls;

pub use channel::ConstrictionSpec;
pub use error::GeometryError;
pub use shape::{FreeSide, Shape, SurfaceContact};
pub use walls::{Geometry, Wall};

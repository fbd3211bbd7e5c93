//! ParaView export of a run: VTK XML files and PVD time collections.
//!
//! [`export_vtk`] writes, into one directory:
//!
//! - `<name>_spheres_NNNNNN.vtp`, one VTK XML PolyData file per [`SphereFrame`]: points = sphere
//!   centres (m); point data `radius` (Float64), `velocity` (Float64 × 3), `omega` (Float64 × 3),
//!   `id` (Int64), `rod` (Int32), `orientation` (Float64 × 4, the unit quaternion as
//!   `x, y, z, w`, glam's order); cells: one `VTK_VERTEX` per sphere (`Verts`) and one two-point
//!   line per bond (`Lines`). In ParaView: Glyph filter, glyph type Sphere, scale array `radius`,
//!   scale factor 2 (the glyph source has unit *diameter*), to draw the spheres.
//! - `<name>_fluid_NNNNNN.vti`, one VTK XML ImageData file per [`FluidSlice`]: a one-point-thick
//!   image on the slice's cell centres (`Origin` = the slice origin, `Spacing` = the cell size,
//!   extent `dims[0] × dims[1] × 1` along the slice's two in-plane axes), point data `speed`,
//!   `pressure` (Float64) and `velocity` (Float64 × 3); solid cells stay NaN.
//! - `<name>_walls.vtp`: the static walls as triangles clipped to the domain box, with the cell
//!   array `wall` (Int32, the index into [`StaticScene::walls`]); see [`wall_mesh`].
//! - `<name>_spheres.pvd` and `<name>_fluid.pvd`: PVD collections of the per-frame files with
//!   `timestep` = simulated time (s); written only when there is at least one frame / slice.
//!
//! # Encoding
//!
//! Data arrays are inline binary (`format="binary"`): little-endian values preceded by a
//! `UInt64` byte count, base64-encoded (`header_type="UInt64"`, no compression). Chosen over
//! ASCII because it is exact (every `f64`, NaN included, round-trips bit for bit) and compact
//! (4/3 × 8 bytes per `Float64` against ~24 characters in shortest round-trip decimal); over
//! appended raw binary because every file stays a well-formed XML text that a test or a reader
//! can parse element by element without byte offsets. ParaView's XML readers read it natively.
//! Attributes (`Origin`, `Spacing`, `timestep`) use Rust's shortest round-trip `{:e}` form.
//!
//! # Wall triangulation
//!
//! Every wall becomes planar polygons (a plane: a square larger than the box; a box: 6 faces; a
//! cylinder: [`CYLINDER_SEGMENTS`] side quads and two caps; an extruded polygon: a side quad per
//! edge and two caps, concave caps ear-clipped into triangles first). Each convex piece is then
//! clipped by the six half-spaces of the domain box (Sutherland–Hodgman, exact for a convex
//! piece against a convex box) and fanned into triangles. Clipping after triangulation keeps a
//! concave cap correct: Sutherland–Hodgman on a concave polygon can leave zero-width bridges
//! along the clip boundary that a triangulator would then have to untangle. Only the part of
//! each wall surface inside the box is kept; no faces are added where the box cuts a solid.
//! Triangles are oriented with their normals pointing into free space.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use geometry::{FreeSide, Shape};
use glam::{DVec2, DVec3};

use crate::model::{FluidSlice, SphereFrame, StaticScene};

/// Number of segments a cylinder's circle is tessellated into: chord sagitta
/// `r (1 − cos(π/96)) = 5.4e-4 r`, side area `sin(π/96)/(π/96) = 1 − 1.8e-4` of the true area.
pub const CYLINDER_SEGMENTS: usize = 96;

/// Why an export failed; every variant names the file concerned.
#[derive(Debug, thiserror::Error)]
pub enum VtkError {
    /// A file or directory could not be created or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The data handed in are inconsistent (mismatched array lengths, a bond index out of range,
    /// a bad export name, …).
    #[error("{path}: {reason}")]
    Invalid {
        /// The file that was to be written.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// What kind of data a written file holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VtkFileKind {
    /// Spheres and bonds of one frame (`.vtp`).
    Spheres,
    /// One fluid slice (`.vti`).
    Fluid,
    /// The static walls (`.vtp`).
    Walls,
    /// A PVD time collection (`.pvd`).
    Collection,
}

/// One file written by [`export_vtk`].
#[derive(Debug, Clone, PartialEq)]
pub struct VtkFile {
    /// Where it was written.
    pub path: PathBuf,
    /// What it holds.
    pub kind: VtkFileKind,
    /// Number of points (for a collection: number of datasets indexed).
    pub points: usize,
    /// Number of cells (spheres: verts + lines; fluid: image cells of the 2D image, i.e.
    /// `(dims[0] − 1)(dims[1] − 1)`; walls: triangles; collection: 0).
    pub cells: usize,
    /// Simulated time (s) of a per-frame file.
    pub time: Option<f64>,
    /// File size (bytes).
    pub bytes: u64,
}

/// The list of files an export wrote, in writing order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VtkExport {
    /// Every file written.
    pub files: Vec<VtkFile>,
}

impl VtkExport {
    /// The files of one kind.
    pub fn of_kind(&self, kind: VtkFileKind) -> impl Iterator<Item = &VtkFile> {
        self.files.iter().filter(move |f| f.kind == kind)
    }

    /// Total size of the files written (bytes).
    pub fn total_bytes(&self) -> u64 {
        self.files.iter().map(|f| f.bytes).sum()
    }
}

/// The static walls as a triangle mesh clipped to the domain box.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WallMesh {
    /// Vertices (m).
    pub points: Vec<DVec3>,
    /// Triangles as indices into `points`, counter-clockwise seen from free space.
    pub triangles: Vec<[u32; 3]>,
    /// Wall index (into [`StaticScene::walls`]) of each triangle.
    pub wall: Vec<u32>,
}

impl WallMesh {
    /// Area of triangle `t` (m²).
    pub fn triangle_area(&self, t: usize) -> f64 {
        let [a, b, c] = self.triangles[t].map(|i| self.points[i as usize]);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Total area of the triangles of wall `w` (m²).
    pub fn wall_area(&self, w: u32) -> f64 {
        (0..self.triangles.len())
            .filter(|&t| self.wall[t] == w)
            .map(|t| self.triangle_area(t))
            .sum()
    }
}

/// Writes the ParaView files of a run into `out_dir` (created if missing), named after `name`
/// (see the module docs for the file layout), and lists what was written.
pub fn export_vtk(
    frames: &[SphereFrame],
    slices: &[FluidSlice],
    scene: &StaticScene,
    out_dir: &Path,
    name: &str,
) -> Result<VtkExport, VtkError> {
    if name.is_empty() || name.contains(['/', '\\']) || name == "." || name == ".." {
        return Err(VtkError::Invalid {
            path: out_dir.join(name),
            reason: format!("export name {name:?} must be a non-empty file-name stem"),
        });
    }
    fs::create_dir_all(out_dir).map_err(|source| VtkError::Io {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let mut export = VtkExport::default();

    let mut sphere_entries = Vec::with_capacity(frames.len());
    for (k, frame) in frames.iter().enumerate() {
        let file = format!("{name}_spheres_{k:06}.vtp");
        let path = out_dir.join(&file);
        let (xml, points, cells) = spheres_xml(frame, &path)?;
        let bytes = write_file(&path, &xml)?;
        export.files.push(VtkFile {
            path,
            kind: VtkFileKind::Spheres,
            points,
            cells,
            time: Some(frame.time),
            bytes,
        });
        sphere_entries.push((frame.time, file));
    }

    let mut fluid_entries = Vec::with_capacity(slices.len());
    for (k, slice) in slices.iter().enumerate() {
        let file = format!("{name}_fluid_{k:06}.vti");
        let path = out_dir.join(&file);
        let (xml, points, cells) = slice_xml(slice, &path)?;
        let bytes = write_file(&path, &xml)?;
        export.files.push(VtkFile {
            path,
            kind: VtkFileKind::Fluid,
            points,
            cells,
            time: Some(slice.time),
            bytes,
        });
        fluid_entries.push((slice.time, file));
    }

    let path = out_dir.join(format!("{name}_walls.vtp"));
    let mesh = wall_mesh(scene);
    let xml = walls_xml(&mesh);
    let bytes = write_file(&path, &xml)?;
    export.files.push(VtkFile {
        path,
        kind: VtkFileKind::Walls,
        points: mesh.points.len(),
        cells: mesh.triangles.len(),
        time: None,
        bytes,
    });

    for (entries, suffix) in [(&sphere_entries, "spheres"), (&fluid_entries, "fluid")] {
        if entries.is_empty() {
            continue;
        }
        let path = out_dir.join(format!("{name}_{suffix}.pvd"));
        let xml = pvd_xml(entries);
        let bytes = write_file(&path, &xml)?;
        export.files.push(VtkFile {
            path,
            kind: VtkFileKind::Collection,
            points: entries.len(),
            cells: 0,
            time: None,
            bytes,
        });
    }
    Ok(export)
}

fn write_file(path: &Path, text: &str) -> Result<u64, VtkError> {
    fs::write(path, text).map_err(|source| VtkError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(text.len() as u64)
}

fn invalid(path: &Path, reason: String) -> VtkError {
    VtkError::Invalid {
        path: path.to_path_buf(),
        reason,
    }
}

// ---------------------------------------------------------------------------------------------
// XML pieces

const HEADER_VTP: &str = "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" \
                          byte_order=\"LittleEndian\" header_type=\"UInt64\">\n";
const HEADER_VTI: &str = "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" \
                          byte_order=\"LittleEndian\" header_type=\"UInt64\">\n";

/// Base64 (RFC 4648, with padding) of `bytes`, appended to `out`.
fn base64_into(out: &mut String, bytes: &[u8]) {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    out.reserve(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        let sextet = |k: u32| char::from(ALPHABET[((n >> (18 - 6 * k)) & 63) as usize]);
        out.push(sextet(0));
        out.push(sextet(1));
        out.push(if chunk.len() > 1 { sextet(2) } else { '=' });
        out.push(if chunk.len() > 2 { sextet(3) } else { '=' });
    }
}

/// A binary `DataArray` element of `ncomp`-component values already as little-endian bytes.
fn data_array(out: &mut String, name: &str, ty: &str, ncomp: usize, le_bytes: &[u8]) {
    let _ = writeln!(
        out,
        "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{ncomp}\" \
         format=\"binary\">"
    );
    let mut payload = Vec::with_capacity(8 + le_bytes.len());
    payload.extend_from_slice(&(le_bytes.len() as u64).to_le_bytes());
    payload.extend_from_slice(le_bytes);
    base64_into(out, &payload);
    out.push_str("\n</DataArray>\n");
}

fn f64_bytes(values: impl IntoIterator<Item = f64>) -> Vec<u8> {
    values.into_iter().flat_map(f64::to_le_bytes).collect()
}

fn f64_array(out: &mut String, name: &str, ncomp: usize, v: impl IntoIterator<Item = f64>) {
    data_array(out, name, "Float64", ncomp, &f64_bytes(v));
}

fn i64_array(out: &mut String, name: &str, v: impl IntoIterator<Item = i64>) {
    let bytes: Vec<u8> = v.into_iter().flat_map(i64::to_le_bytes).collect();
    data_array(out, name, "Int64", 1, &bytes);
}

fn i32_array(out: &mut String, name: &str, v: impl IntoIterator<Item = i32>) {
    let bytes: Vec<u8> = v.into_iter().flat_map(i32::to_le_bytes).collect();
    data_array(out, name, "Int32", 1, &bytes);
}

fn vec3s(v: &[DVec3]) -> impl Iterator<Item = f64> + '_ {
    v.iter().flat_map(|p| p.to_array())
}

/// A cell block (`Verts`, `Lines`, `Polys`) of cells with `per_cell` points each.
fn cell_block(out: &mut String, tag: &str, connectivity: &[i64], per_cell: usize) {
    let _ = writeln!(out, "<{tag}>");
    i64_array(out, "connectivity", connectivity.iter().copied());
    let ncells = connectivity.len() / per_cell.max(1);
    i64_array(out, "offsets", (1..=ncells).map(|c| (c * per_cell) as i64));
    let _ = writeln!(out, "</{tag}>");
}

/// The `.vtp` text of one frame, with its point and cell counts.
fn spheres_xml(frame: &SphereFrame, path: &Path) -> Result<(String, usize, usize), VtkError> {
    let n = frame.id.len();
    let lens = [
        ("rod", frame.rod.len()),
        ("radius", frame.radius.len()),
        ("position", frame.position.len()),
        ("velocity", frame.velocity.len()),
        ("omega", frame.omega.len()),
        ("orientation", frame.orientation.len()),
    ];
    for (field, len) in lens {
        if len != n {
            return Err(invalid(
                path,
                format!(
                    "frame at step {} (t = {:e} s): `{field}` has {len} entries, `id` has {n}",
                    frame.step, frame.time
                ),
            ));
        }
    }
    for (b, &[i, j]) in frame.bonds.iter().enumerate() {
        if i as usize >= n || j as usize >= n {
            return Err(invalid(
                path,
                format!(
                    "frame at step {}: bond {b} joins spheres {i} and {j}, but there are {n} spheres",
                    frame.step
                ),
            ));
        }
    }
    let ids = frame
        .id
        .iter()
        .map(|&id| {
            i64::try_from(id).map_err(|_| {
                invalid(
                    path,
                    format!("sphere id {id} does not fit the Int64 `id` array"),
                )
            })
        })
        .collect::<Result<Vec<i64>, _>>()?;
    let rods = frame
        .rod
        .iter()
        .map(|&r| {
            i32::try_from(r).map_err(|_| {
                invalid(
                    path,
                    format!("rod index {r} does not fit the Int32 `rod` array"),
                )
            })
        })
        .collect::<Result<Vec<i32>, _>>()?;

    let nb = frame.bonds.len();
    let mut s = String::with_capacity(200 + n * 200 + nb * 60);
    s.push_str(HEADER_VTP);
    let _ = writeln!(
        s,
        "<!-- rodflow spheres: t = {:e} s, step {} -->\n<PolyData>\n<Piece NumberOfPoints=\"{n}\" \
         NumberOfVerts=\"{n}\" NumberOfLines=\"{nb}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">",
        frame.time, frame.step
    );
    s.push_str("<PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
    f64_array(&mut s, "radius", 1, frame.radius.iter().copied());
    f64_array(&mut s, "velocity", 3, vec3s(&frame.velocity));
    f64_array(&mut s, "omega", 3, vec3s(&frame.omega));
    i64_array(&mut s, "id", ids);
    i32_array(&mut s, "rod", rods);
    f64_array(
        &mut s,
        "orientation",
        4,
        frame.orientation.iter().flat_map(|q| q.to_array()),
    );
    s.push_str("</PointData>\n<Points>\n");
    f64_array(&mut s, "Points", 3, vec3s(&frame.position));
    s.push_str("</Points>\n");
    let verts: Vec<i64> = (0..n as i64).collect();
    cell_block(&mut s, "Verts", &verts, 1);
    let lines: Vec<i64> = frame.bonds.iter().flat_map(|b| b.map(i64::from)).collect();
    cell_block(&mut s, "Lines", &lines, 2);
    s.push_str("</Piece>\n</PolyData>\n</VTKFile>\n");
    Ok((s, n, n + nb))
}

/// The two in-plane axes of a slice with normal `axis`, in increasing order.
fn in_plane_axes(axis: usize) -> [usize; 2] {
    match axis {
        0 => [1, 2],
        1 => [0, 2],
        _ => [0, 1],
    }
}

/// The `.vti` text of one slice, with its point and cell counts.
fn slice_xml(slice: &FluidSlice, path: &Path) -> Result<(String, usize, usize), VtkError> {
    if slice.normal_axis > 2 {
        return Err(invalid(
            path,
            format!("slice normal_axis {} is not 0, 1 or 2", slice.normal_axis),
        ));
    }
    let [d0, d1] = slice.dims;
    if d0 == 0 || d1 == 0 {
        return Err(invalid(path, format!("slice dims {d0} x {d1} are empty")));
    }
    for (k, &h) in slice.cell_size.iter().enumerate() {
        if !(h.is_finite() && h > 0.0) {
            return Err(invalid(
                path,
                format!("slice cell_size[{k}] = {h:e} must be finite and > 0"),
            ));
        }
    }
    let n = d0 * d1;
    for (field, len) in [
        ("velocity", slice.velocity.len()),
        ("speed", slice.speed.len()),
        ("pressure", slice.pressure.len()),
    ] {
        if len != n {
            return Err(invalid(
                path,
                format!(
                    "slice at step {} (t = {:e} s): `{field}` has {len} entries, dims {d0} x {d1} \
                     need {n}",
                    slice.step, slice.time
                ),
            ));
        }
    }
    let axes = in_plane_axes(slice.normal_axis);
    let mut extent_hi = [0usize; 3];
    extent_hi[axes[0]] = d0 - 1;
    extent_hi[axes[1]] = d1 - 1;
    let mut spacing = [slice.cell_size[0].min(slice.cell_size[1]); 3];
    spacing[axes[0]] = slice.cell_size[0];
    spacing[axes[1]] = slice.cell_size[1];
    let extent = format!("0 {} 0 {} 0 {}", extent_hi[0], extent_hi[1], extent_hi[2]);
    let o = slice.origin;

    let mut s = String::with_capacity(400 + n * 80);
    s.push_str(HEADER_VTI);
    let _ = writeln!(
        s,
        "<!-- rodflow fluid slice: t = {:e} s, step {}, normal axis {} -->\n<ImageData \
         WholeExtent=\"{extent}\" Origin=\"{:e} {:e} {:e}\" Spacing=\"{:e} {:e} {:e}\" \
         Direction=\"1 0 0 0 1 0 0 0 1\">\n<Piece Extent=\"{extent}\">",
        slice.time,
        slice.step,
        slice.normal_axis,
        o.x,
        o.y,
        o.z,
        spacing[0],
        spacing[1],
        spacing[2]
    );
    s.push_str("<PointData Scalars=\"speed\" Vectors=\"velocity\">\n");
    f64_array(&mut s, "speed", 1, slice.speed.iter().copied());
    f64_array(&mut s, "pressure", 1, slice.pressure.iter().copied());
    f64_array(&mut s, "velocity", 3, vec3s(&slice.velocity));
    s.push_str("</PointData>\n<CellData>\n</CellData>\n</Piece>\n</ImageData>\n</VTKFile>\n");
    let cells = (d0 - 1).max(1) * (d1 - 1).max(1);
    Ok((s, n, cells))
}

fn walls_xml(mesh: &WallMesh) -> String {
    let np = mesh.points.len();
    let nt = mesh.triangles.len();
    let mut s = String::with_capacity(400 + np * 40 + nt * 40);
    s.push_str(HEADER_VTP);
    let _ = writeln!(
        s,
        "<!-- rodflow static walls, clipped to the domain box; cell array `wall` = wall index \
         -->\n<PolyData>\n<Piece NumberOfPoints=\"{np}\" NumberOfVerts=\"0\" NumberOfLines=\"0\" \
         NumberOfStrips=\"0\" NumberOfPolys=\"{nt}\">"
    );
    s.push_str("<CellData Scalars=\"wall\">\n");
    i32_array(&mut s, "wall", mesh.wall.iter().map(|&w| w as i32));
    s.push_str("</CellData>\n<Points>\n");
    f64_array(&mut s, "Points", 3, vec3s(&mesh.points));
    s.push_str("</Points>\n");
    let conn: Vec<i64> = mesh
        .triangles
        .iter()
        .flat_map(|t| t.map(i64::from))
        .collect();
    cell_block(&mut s, "Polys", &conn, 3);
    s.push_str("</Piece>\n</PolyData>\n</VTKFile>\n");
    s
}

/// XML attribute escaping for file names.
fn xml_escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn pvd_xml(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" \
         byte_order=\"LittleEndian\">\n<Collection>\n",
    );
    for (t, file) in entries {
        let _ = writeln!(
            s,
            "<DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{}\"/>",
            xml_escape(file)
        );
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    s
}

// ---------------------------------------------------------------------------------------------
// Wall surfaces

/// The walls of `scene` as triangles clipped to its domain box (see the module docs).
pub fn wall_mesh(scene: &StaticScene) -> WallMesh {
    let mut mesh = WallMesh::default();
    let (lo, hi) = (scene.domain_min, scene.domain_max);
    let diag = (hi - lo).length();
    let tol = 1e-12 * diag.max(f64::MIN_POSITIVE);
    for (w, wall) in scene.walls.iter().enumerate() {
        let mut pieces: Vec<(Vec<DVec3>, DVec3)> = Vec::new();
        wall_pieces(&wall.shape, lo, hi, &mut pieces);
        for (poly, free_normal) in pieces {
            let clipped = clip_to_box(poly, lo, hi, tol);
            emit_fan(&mut mesh, w as u32, &clipped, free_normal, tol);
        }
    }
    mesh
}

/// Convex planar pieces of a wall's surface, each with a normal pointing into free space (not
/// necessarily unit).
fn wall_pieces(shape: &Shape, lo: DVec3, hi: DVec3, out: &mut Vec<(Vec<DVec3>, DVec3)>) {
    match shape {
        Shape::Plane { point, normal } => {
            let n = normal.normalize_or_zero();
            if n == DVec3::ZERO {
                return;
            }
            let centre = 0.5 * (lo + hi);
            let foot = centre - n.dot(centre - *point) * n;
            let half = (hi - lo).length() + (foot - centre).length();
            let (u, v) = n.any_orthonormal_pair();
            let quad = vec![
                foot + half * (-u - v),
                foot + half * (u - v),
                foot + half * (u + v),
                foot + half * (-u + v),
            ];
            out.push((quad, n));
        }
        Shape::Box { min, max, free } => {
            let sign = match free {
                FreeSide::Outside => 1.0,
                FreeSide::Inside => -1.0,
            };
            for axis in 0..3 {
                let b = (axis + 1) % 3;
                let c = (axis + 2) % 3;
                for side in 0..2 {
                    let coord = if side == 0 { min[axis] } else { max[axis] };
                    let mut outward = DVec3::ZERO;
                    outward[axis] = if side == 0 { -1.0 } else { 1.0 };
                    let corner = |sb: f64, sc: f64| {
                        let mut p = DVec3::ZERO;
                        p[axis] = coord;
                        p[b] = sb;
                        p[c] = sc;
                        p
                    };
                    let quad = vec![
                        corner(min[b], min[c]),
                        corner(max[b], min[c]),
                        corner(max[b], max[c]),
                        corner(min[b], max[c]),
                    ];
                    out.push((quad, sign * outward));
                }
            }
        }
        Shape::Cylinder {
            start,
            end,
            radius,
            free,
        } => {
            let axis = *end - *start;
            let Some(dir) = axis.try_normalize() else {
                return;
            };
            let sign = match free {
                FreeSide::Outside => 1.0,
                FreeSide::Inside => -1.0,
            };
            let (u, v) = dir.any_orthonormal_pair();
            let m = CYLINDER_SEGMENTS;
            let ring: Vec<DVec3> = (0..m)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / m as f64;
                    *radius * (a.cos() * u + a.sin() * v)
                })
                .collect();
            for k in 0..m {
                let (r0, r1) = (ring[k], ring[(k + 1) % m]);
                let quad = vec![*start + r0, *start + r1, *end + r1, *end + r0];
                out.push((quad, sign * (r0 + r1)));
            }
            out.push((ring.iter().map(|r| *start + *r).collect(), -sign * dir));
            out.push((ring.iter().map(|r| *end + *r).collect(), sign * dir));
        }
        Shape::ExtrudedPolygon {
            vertices,
            z_min,
            z_max,
            free,
        } => {
            let n = vertices.len();
            if n < 3 {
                return;
            }
            let sign = match free {
                FreeSide::Outside => 1.0,
                FreeSide::Inside => -1.0,
            };
            let pts: Vec<DVec2> = vertices.iter().map(|&[x, y]| DVec2::new(x, y)).collect();
            // Twice the signed area: > 0 for counter-clockwise vertices.
            let area2: f64 = (0..n).map(|i| pts[i].perp_dot(pts[(i + 1) % n])).sum();
            let ccw = if area2 >= 0.0 { 1.0 } else { -1.0 };
            for i in 0..n {
                let (a, b) = (pts[i], pts[(i + 1) % n]);
                let e = b - a;
                // Outward normal of the solid prism at edge i.
                let outward = ccw * DVec3::new(e.y, -e.x, 0.0);
                let quad = vec![
                    DVec3::new(a.x, a.y, *z_min),
                    DVec3::new(b.x, b.y, *z_min),
                    DVec3::new(b.x, b.y, *z_max),
                    DVec3::new(a.x, a.y, *z_max),
                ];
                out.push((quad, sign * outward));
            }
            for tri in ear_clip(&pts) {
                for (z, outward) in [(*z_min, -DVec3::Z), (*z_max, DVec3::Z)] {
                    let t = tri
                        .iter()
                        .map(|&k| DVec3::new(pts[k].x, pts[k].y, z))
                        .collect();
                    out.push((t, sign * outward));
                }
            }
        }
    }
}

/// Triangulates a simple polygon (either orientation, possibly concave) by ear clipping:
/// `n − 2` triangles (fewer if some vertices are collinear), as vertex indices.
fn ear_clip(pts: &[DVec2]) -> Vec<[usize; 3]> {
    let n = pts.len();
    let area2: f64 = (0..n).map(|i| pts[i].perp_dot(pts[(i + 1) % n])).sum();
    let mut idx: Vec<usize> = if area2 >= 0.0 {
        (0..n).collect()
    } else {
        (0..n).rev().collect()
    };
    let scale = pts
        .iter()
        .fold(0.0f64, |m, p| m.max(p.x.abs()).max(p.y.abs()))
        .max(f64::MIN_POSITIVE);
    let eps = 1e-14 * scale * scale;
    let cross = |a: DVec2, b: DVec2, c: DVec2| (b - a).perp_dot(c - a);
    let mut tris = Vec::with_capacity(n.saturating_sub(2));
    while idx.len() > 3 {
        let m = idx.len();
        let mut clipped = None;
        let mut fallback = None;
        for k in 0..m {
            let (ia, ib, ic) = (idx[(k + m - 1) % m], idx[k], idx[(k + 1) % m]);
            let (a, b, c) = (pts[ia], pts[ib], pts[ic]);
            let turn = cross(a, b, c);
            if turn.abs() <= eps {
                // Collinear (or a zero-length edge): drop the vertex, no triangle lost.
                clipped = Some((k, None));
                break;
            }
            if turn < 0.0 {
                continue; // reflex
            }
            fallback.get_or_insert(k);
            let blocked = idx.iter().any(|&j| {
                if j == ia || j == ib || j == ic {
                    return false;
                }
                let p = pts[j];
                if p == a || p == b || p == c {
                    return false;
                }
                cross(a, b, p) >= 0.0 && cross(b, c, p) >= 0.0 && cross(c, a, p) >= 0.0
            });
            if !blocked {
                clipped = Some((k, Some([ia, ib, ic])));
                break;
            }
        }
        // A simple polygon always has an ear; the fallback only guards against round-off.
        let (k, tri) = match clipped {
            Some(c) => c,
            None => {
                let k = fallback.unwrap_or(0);
                (k, Some([idx[(k + m - 1) % m], idx[k], idx[(k + 1) % m]]))
            }
        };
        if let Some(t) = tri {
            tris.push(t);
        }
        idx.remove(k);
    }
    if idx.len() == 3 && cross(pts[idx[0]], pts[idx[1]], pts[idx[2]]).abs() > eps {
        tris.push([idx[0], idx[1], idx[2]]);
    }
    tris
}

/// Sutherland–Hodgman clip of a convex planar polygon by the box `[lo, hi]`; points up to
/// `tol` outside a face count as inside.
fn clip_to_box(mut poly: Vec<DVec3>, lo: DVec3, hi: DVec3, tol: f64) -> Vec<DVec3> {
    for axis in 0..3 {
        for (bound, keep_below) in [(lo[axis], false), (hi[axis], true)] {
            if poly.is_empty() {
                return poly;
            }
            // Signed distance inside the half-space (>= 0 kept).
            let inside = |p: &DVec3| {
                if keep_below {
                    bound - p[axis]
                } else {
                    p[axis] - bound
                }
            };
            let mut next = Vec::with_capacity(poly.len() + 2);
            for i in 0..poly.len() {
                let a = poly[i];
                let b = poly[(i + 1) % poly.len()];
                let (da, db) = (inside(&a), inside(&b));
                let (ina, inb) = (da >= -tol, db >= -tol);
                if ina {
                    next.push(a);
                }
                if ina != inb {
                    let t = da / (da - db);
                    let mut p = a + t * (b - a);
                    p[axis] = bound;
                    next.push(p);
                }
            }
            poly = next;
        }
    }
    poly
}

/// Appends a convex planar polygon as a triangle fan oriented along `free_normal`, skipping
/// repeated vertices and degenerate pieces.
fn emit_fan(mesh: &mut WallMesh, wall: u32, poly: &[DVec3], free_normal: DVec3, tol: f64) {
    let mut pts: Vec<DVec3> = Vec::with_capacity(poly.len());
    for &p in poly {
        if pts.last().is_none_or(|q: &DVec3| (p - *q).length() > tol) {
            pts.push(p);
        }
    }
    while pts.len() > 1 && (pts[0] - pts[pts.len() - 1]).length() <= tol {
        pts.pop();
    }
    if pts.len() < 3 {
        return;
    }
    // Newell normal of the polygon.
    let mut normal = DVec3::ZERO;
    for i in 0..pts.len() {
        normal += pts[i].cross(pts[(i + 1) % pts.len()]);
    }
    if normal.length() <= tol * tol {
        return;
    }
    if normal.dot(free_normal) < 0.0 {
        pts.reverse();
    }
    let base = mesh.points.len() as u32;
    mesh.points.extend_from_slice(&pts);
    for k in 1..pts.len() as u32 - 1 {
        let tri = [base, base + k, base + k + 1];
        let [a, b, c] = tri.map(|i| mesh.points[i as usize]);
        if (b - a).cross(c - a).length() > tol * tol {
            mesh.triangles.push(tri);
            mesh.wall.push(wall);
        }
    }
}

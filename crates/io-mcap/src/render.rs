//! A PNG picture of one frame, drawn by a small built-in rasteriser (no graphics or font
//! crate): [`render_png`].
//!
//! The view looks along the slice normal (the slice's `normal_axis`, else
//! [`RenderOptions::normal_axis`], default z): the first in-plane axis (in increasing order, as
//! in [`FluidSlice`]) points right, the second up, and the image spans the domain box in those
//! two axes. Layers, bottom to top:
//!
//! 1. background: the slice's speed through [`viridis`] on the slice's cells (nearest cell, so
//!    every pixel shows one cell's value exactly); NaN cells [`NAN_GREY`]; pixels outside the
//!    slice's cells (or with no slice) [`BACKGROUND`];
//! 2. walls: [`WALL_GREY`] wherever `Geometry::signed_distance < 0` at the pixel centre on the
//!    slice plane (any wall shape);
//! 3. bonds: [`BOND_COLOUR`] lines between sphere centres (under the spheres, so they show where
//!    bonded spheres are apart or small on screen);
//! 4. spheres: discs of the sphere radius coloured by rod ([`rod_colour`]) with an
//!    [`OUTLINE`] rim, drawn in increasing order along the view normal (nearer on top);
//! 5. a legend strip under the picture: the colour bar with its minimum and maximum speed (m/s)
//!    and a scale bar with its length in µm, in a built-in 5-pixel-high digit font scaled up.
//!
//! The file is 8-bit RGB, non-interlaced, written with the `png` crate. The numbers of the
//! legend are also returned in the [`RenderReport`].

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use geometry::Geometry;
use glam::DVec3;

use crate::model::{FluidSlice, SphereFrame, StaticScene};

/// Grey of solid walls in the picture plane.
pub const WALL_GREY: [u8; 3] = [110, 110, 110];
/// Grey of fluid cells whose speed is NaN (solid cells of the slice).
pub const NAN_GREY: [u8; 3] = [175, 175, 175];
/// Colour where there is no fluid data (outside the slice, or no slice) and of the legend strip.
pub const BACKGROUND: [u8; 3] = [255, 255, 255];
/// Rim colour of the sphere discs.
pub const OUTLINE: [u8; 3] = [20, 20, 20];
/// Colour of bond lines.
pub const BOND_COLOUR: [u8; 3] = [45, 45, 45];
/// Colour of the legend text and scale bar.
pub const TEXT_COLOUR: [u8; 3] = [0, 0, 0];

/// Largest image side accepted (pixels).
pub const MAX_SIDE_PX: u32 = 16384;

/// The viridis colormap sampled at t = 0, 0.1, …, 1 (sRGB, from the published matplotlib map).
const VIRIDIS: [[u8; 3]; 11] = [
    [0x44, 0x01, 0x54],
    [0x48, 0x24, 0x75],
    [0x41, 0x44, 0x87],
    [0x35, 0x5f, 0x8d],
    [0x2a, 0x78, 0x8e],
    [0x21, 0x91, 0x8c],
    [0x22, 0xa8, 0x84],
    [0x44, 0xbf, 0x70],
    [0x7a, 0xd1, 0x51],
    [0xbd, 0xdf, 0x26],
    [0xfd, 0xe7, 0x25],
];

/// Rod colours, cycled by rod index: saturated hues that stand out on viridis.
const ROD_COLOURS: [[u8; 3]; 8] = [
    [228, 26, 28],
    [255, 127, 0],
    [255, 255, 255],
    [0, 191, 255],
    [247, 129, 191],
    [166, 86, 40],
    [231, 41, 138],
    [255, 235, 60],
];

/// Viridis colour of `t ∈ [0, 1]` (clamped; NaN gives [`NAN_GREY`]): linear interpolation
/// between the 11 published samples.
pub fn viridis(t: f64) -> [u8; 3] {
    if t.is_nan() {
        return NAN_GREY;
    }
    let x = t.clamp(0.0, 1.0) * 10.0;
    let k = (x.floor() as usize).min(9);
    let f = x - k as f64;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    std::array::from_fn(|c| {
        (f64::from(a[c]) + f * (f64::from(b[c]) - f64::from(a[c]))).round() as u8
    })
}

/// Fill colour of the spheres of rod `rod`.
pub fn rod_colour(rod: u32) -> [u8; 3] {
    ROD_COLOURS[rod as usize % ROD_COLOURS.len()]
}

/// How to draw the picture.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Image width (pixels); the height follows from the domain's aspect (plus the legend).
    pub width_px: u32,
    /// Speed mapped to the ends of the colormap (m/s); `None`: the finite min and max of the
    /// slice.
    pub speed_range: Option<[f64; 2]>,
    /// View normal when no slice is given (0 = x, 1 = y, 2 = z).
    pub normal_axis: usize,
    /// Position along the normal of the plane where walls are sampled when no slice is given
    /// (m); `None`: the middle of the domain.
    pub plane_position: Option<f64>,
    /// Draw the legend strip (colour bar, scale bar) under the picture.
    pub legend: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            width_px: 1200,
            speed_range: None,
            normal_axis: 2,
            plane_position: None,
            legend: true,
        }
    }
}

/// What was drawn, and the mapping from the domain to pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderReport {
    /// The file written.
    pub path: PathBuf,
    /// Image width (pixels).
    pub width_px: u32,
    /// Image height including the legend strip (pixels).
    pub height_px: u32,
    /// Height of the picture of the domain (rows `0..scene_height_px`; the legend is below).
    pub scene_height_px: u32,
    /// Size of one pixel in the domain (m).
    pub pixel_size: f64,
    /// View normal axis (0 = x, 1 = y, 2 = z).
    pub normal_axis: usize,
    /// World axes along the image's right and up directions.
    pub axes: [usize; 2],
    /// Position of the drawn plane along the normal (m).
    pub plane_position: f64,
    /// World coordinates (along `axes`) of the picture's left edge and top edge (m).
    pub view_left_top: [f64; 2],
    /// Speed range of the colormap (m/s), if a slice with finite speeds was drawn.
    pub speed_range: Option<[f64; 2]>,
    /// Length of the scale bar (µm).
    pub scale_bar_um: f64,
    /// Length of the scale bar (pixels).
    pub scale_bar_px: u32,
    /// Spheres drawn (all of the frame).
    pub spheres_drawn: usize,
    /// Bonds drawn.
    pub bonds_drawn: usize,
    /// Pixels of the picture painted as wall.
    pub wall_pixels: usize,
}

impl RenderReport {
    /// The pixel `(column, row)` whose area contains the projection of `p`, if inside the
    /// picture of the domain.
    pub fn pixel_of(&self, p: DVec3) -> Option<(u32, u32)> {
        let x = (p[self.axes[0]] - self.view_left_top[0]) / self.pixel_size;
        let y = (self.view_left_top[1] - p[self.axes[1]]) / self.pixel_size;
        if x >= 0.0
            && y >= 0.0
            && x < f64::from(self.width_px)
            && y < f64::from(self.scene_height_px)
        {
            Some((x as u32, y as u32))
        } else {
            None
        }
    }

    /// The point of the drawn plane at the centre of pixel `(column, row)`.
    pub fn pixel_centre(&self, column: u32, row: u32) -> DVec3 {
        let mut p = DVec3::ZERO;
        p[self.normal_axis] = self.plane_position;
        p[self.axes[0]] = self.view_left_top[0] + (f64::from(column) + 0.5) * self.pixel_size;
        p[self.axes[1]] = self.view_left_top[1] - (f64::from(row) + 0.5) * self.pixel_size;
        p
    }
}

/// Why a render failed; every variant names the output path.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The inputs are inconsistent (mismatched array lengths, an empty domain, a bad size, …).
    #[error("{path}: {reason}")]
    Invalid {
        /// The file that was to be written.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The file could not be created.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The PNG encoder failed.
    #[error("{path}: PNG encoding: {source}")]
    Png {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: png::EncodingError,
    },
}

/// An RGB canvas with clipped drawing.
struct Canvas {
    w: u32,
    h: u32,
    data: Vec<u8>,
}

impl Canvas {
    fn new(w: u32, h: u32) -> Self {
        let mut data = Vec::with_capacity(w as usize * h as usize * 3);
        for _ in 0..w as usize * h as usize {
            data.extend_from_slice(&BACKGROUND);
        }
        Self { w, h, data }
    }

    fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as u32) < self.w && (y as u32) < self.h {
            let k = 3 * (y as usize * self.w as usize + x as usize);
            self.data[k..k + 3].copy_from_slice(&c);
        }
    }

    fn fill_rect(&mut self, x0: i64, y0: i64, w: i64, h: i64, c: [u8; 3]) {
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                self.set(x, y, c);
            }
        }
    }

    /// Pixels whose centres lie within `half_width` of the segment `a`–`b` (pixel units).
    fn line(&mut self, a: [f64; 2], b: [f64; 2], half_width: f64, c: [u8; 3]) {
        let x0 = (a[0].min(b[0]) - half_width).floor() as i64;
        let x1 = (a[0].max(b[0]) + half_width).ceil() as i64;
        let y0 = (a[1].min(b[1]) - half_width).floor() as i64;
        let y1 = (a[1].max(b[1]) + half_width).ceil() as i64;
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        for y in y0.max(0)..=y1.min(i64::from(self.h)) {
            for x in x0.max(0)..=x1.min(i64::from(self.w)) {
                let (px, py) = (x as f64 + 0.5 - a[0], y as f64 + 0.5 - a[1]);
                let t = if len2 > 0.0 {
                    ((px * dx + py * dy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (ex, ey) = (px - t * dx, py - t * dy);
                if ex * ex + ey * ey <= half_width * half_width {
                    self.set(x, y, c);
                }
            }
        }
    }

    /// A filled disc with a rim of `rim` pixels (none if 0).
    fn disc(&mut self, centre: [f64; 2], radius: f64, rim: f64, fill: [u8; 3]) {
        let r = radius.max(0.75);
        let x0 = (centre[0] - r).floor() as i64;
        let x1 = (centre[0] + r).ceil() as i64;
        let y0 = (centre[1] - r).floor() as i64;
        let y1 = (centre[1] + r).ceil() as i64;
        for y in y0.max(0)..=y1.min(i64::from(self.h)) {
            for x in x0.max(0)..=x1.min(i64::from(self.w)) {
                let (dx, dy) = (x as f64 + 0.5 - centre[0], y as f64 + 0.5 - centre[1]);
                let d = (dx * dx + dy * dy).sqrt();
                if d <= r {
                    self.set(x, y, if d > r - rim { OUTLINE } else { fill });
                }
            }
        }
    }

    /// Text in the built-in 5-row font, top-left at `(x, y)`, each font pixel `s × s`; returns
    /// the width drawn.
    fn text(&mut self, x: i64, y: i64, s: i64, text: &str, c: [u8; 3]) -> i64 {
        let mut cx = x;
        for ch in text.chars() {
            let (width, rows) = glyph(ch);
            for (r, bits) in rows.iter().enumerate() {
                for col in 0..width {
                    if bits & (1 << (width - 1 - col)) != 0 {
                        self.fill_rect(cx + col * s, y + r as i64 * s, s, s, c);
                    }
                }
            }
            cx += (width + 1) * s;
        }
        cx - x
    }
}

/// Width of `text` in the built-in font at scale `s` (pixels).
fn text_width(text: &str, s: i64) -> i64 {
    text.chars().map(|c| (glyph(c).0 + 1) * s).sum()
}

/// The bitmap of a character: its width in font pixels (3, or 5 for `m`) and its 5 rows top to
/// bottom (the highest of the `width` low bits = left column); unknown characters are blank.
fn glyph(c: char) -> (i64, [u8; 5]) {
    if c == 'm' {
        return (5, [0b00000, 0b11110, 0b10101, 0b10101, 0b10101]);
    }
    let rows = match c {
        '0' => [0b111, 0b101, 0b101, 0b101, 0b111],
        '1' => [0b010, 0b110, 0b010, 0b010, 0b111],
        '2' => [0b111, 0b001, 0b111, 0b100, 0b111],
        '3' => [0b111, 0b001, 0b111, 0b001, 0b111],
        '4' => [0b101, 0b101, 0b111, 0b001, 0b001],
        '5' => [0b111, 0b100, 0b111, 0b001, 0b111],
        '6' => [0b111, 0b100, 0b111, 0b101, 0b111],
        '7' => [0b111, 0b001, 0b010, 0b010, 0b010],
        '8' => [0b111, 0b101, 0b111, 0b101, 0b111],
        '9' => [0b111, 0b101, 0b111, 0b001, 0b111],
        '.' => [0b000, 0b000, 0b000, 0b000, 0b010],
        '-' => [0b000, 0b000, 0b111, 0b000, 0b000],
        'E' => [0b111, 0b100, 0b111, 0b100, 0b111],
        'u' => [0b000, 0b000, 0b101, 0b101, 0b111],
        's' => [0b000, 0b111, 0b110, 0b011, 0b111],
        '/' => [0b001, 0b001, 0b010, 0b100, 0b100],
        _ => [0; 5],
    };
    (3, rows)
}

/// A speed label: three significant digits, `1.23E-3` style.
fn speed_label(v: f64) -> String {
    format!("{v:.2e}").to_uppercase()
}

/// The largest 1, 2 or 5 × 10^k not above `x` (x > 0).
fn nice_below(x: f64) -> f64 {
    let p = 10f64.powf(x.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&v| v <= x * (1.0 + 1e-12))
        .unwrap_or(p)
}

/// A scale-bar length label in µm, without trailing zeros.
fn length_label(um: f64) -> String {
    if um >= 1.0 && (um - um.round()).abs() < 1e-9 {
        format!("{} um", um.round() as u64)
    } else {
        let s = format!("{um:.6}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        format!("{s} um")
    }
}

fn invalid(path: &Path, reason: String) -> RenderError {
    RenderError::Invalid {
        path: path.to_path_buf(),
        reason,
    }
}

/// Draws `frame` (and the fluid `slice`, if any) over the walls of `scene` into a PNG at `path`
/// (see the module docs for what is drawn).
pub fn render_png(
    frame: &SphereFrame,
    slice: Option<&FluidSlice>,
    scene: &StaticScene,
    options: &RenderOptions,
    path: &Path,
) -> Result<RenderReport, RenderError> {
    // --- validation
    let n = frame.id.len();
    for (field, len) in [
        ("rod", frame.rod.len()),
        ("radius", frame.radius.len()),
        ("position", frame.position.len()),
    ] {
        if len != n {
            return Err(invalid(
                path,
                format!(
                    "frame at step {}: `{field}` has {len} entries, `id` has {n}",
                    frame.step
                ),
            ));
        }
    }
    if let Some(&[i, j]) = frame
        .bonds
        .iter()
        .find(|b| b[0] as usize >= n || b[1] as usize >= n)
    {
        return Err(invalid(
            path,
            format!(
                "frame at step {}: bond {i}–{j} out of range ({n} spheres)",
                frame.step
            ),
        ));
    }
    let normal_axis = slice.map_or(options.normal_axis, |s| s.normal_axis);
    if normal_axis > 2 {
        return Err(invalid(
            path,
            format!("normal axis {normal_axis} is not 0, 1 or 2"),
        ));
    }
    if let Some(s) = slice {
        let cells = s.dims[0] * s.dims[1];
        if s.speed.len() != cells {
            return Err(invalid(
                path,
                format!(
                    "slice at step {}: `speed` has {} entries, dims {} x {} need {cells}",
                    s.step,
                    s.speed.len(),
                    s.dims[0],
                    s.dims[1]
                ),
            ));
        }
        if !s.cell_size.iter().all(|h| h.is_finite() && *h > 0.0) {
            return Err(invalid(
                path,
                format!("slice cell size {:?} must be finite and > 0", s.cell_size),
            ));
        }
    }
    let axes = match normal_axis {
        0 => [1, 2],
        1 => [0, 2],
        _ => [0, 1],
    };
    let (lo, hi) = (scene.domain_min, scene.domain_max);
    let (ext_u, ext_v) = (hi[axes[0]] - lo[axes[0]], hi[axes[1]] - lo[axes[1]]);
    if !(ext_u.is_finite() && ext_v.is_finite() && ext_u > 0.0 && ext_v > 0.0) {
        return Err(invalid(
            path,
            format!("domain {lo} .. {hi} has no extent in the view plane"),
        ));
    }
    let w = options.width_px;
    if !(16..=MAX_SIDE_PX).contains(&w) {
        return Err(invalid(
            path,
            format!("width_px = {w} must be in 16..={MAX_SIDE_PX}"),
        ));
    }
    let pixel_size = ext_u / f64::from(w);
    let scene_h_f = (ext_v / pixel_size).round().max(1.0);
    if scene_h_f > f64::from(MAX_SIDE_PX) {
        return Err(invalid(
            path,
            format!(
                "the domain's aspect ({ext_u:e} x {ext_v:e} m) needs {scene_h_f} rows at width \
                 {w}, more than {MAX_SIDE_PX}"
            ),
        ));
    }
    let scene_h = scene_h_f as u32;
    let font = i64::from((w / 300).clamp(1, 4));
    let legend_h = if options.legend {
        (14 * font) as u32
    } else {
        0
    };
    let h = scene_h + legend_h;
    let plane_position = slice.map_or_else(
        || {
            options
                .plane_position
                .unwrap_or(0.5 * (lo[normal_axis] + hi[normal_axis]))
        },
        |s| s.origin[normal_axis],
    );
    let left_top = [lo[axes[0]], lo[axes[1]] + scene_h_f * pixel_size];
    let mut report = RenderReport {
        path: path.to_path_buf(),
        width_px: w,
        height_px: h,
        scene_height_px: scene_h,
        pixel_size,
        normal_axis,
        axes,
        plane_position,
        view_left_top: left_top,
        speed_range: None,
        scale_bar_um: 0.0,
        scale_bar_px: 0,
        spheres_drawn: 0,
        bonds_drawn: 0,
        wall_pixels: 0,
    };

    let speed_range = slice.and_then(|s| {
        options.speed_range.or_else(|| {
            let (mn, mx) = s
                .speed
                .iter()
                .filter(|v| v.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                    (a.min(v), b.max(v))
                });
            (mn <= mx).then_some([mn, mx])
        })
    });
    report.speed_range = speed_range;

    // --- background and walls, pixel by pixel
    let geometry = Geometry {
        walls: scene.walls.clone(),
    };
    let mut canvas = Canvas::new(w, h);
    for row in 0..scene_h {
        for col in 0..w {
            let p = report.pixel_centre(col, row);
            let colour = if geometry.signed_distance(p) < 0.0 {
                report.wall_pixels += 1;
                WALL_GREY
            } else if let Some(s) = slice {
                let i = ((p[axes[0]] - s.origin[axes[0]]) / s.cell_size[0] + 0.5).floor();
                let j = ((p[axes[1]] - s.origin[axes[1]]) / s.cell_size[1] + 0.5).floor();
                if i >= 0.0 && j >= 0.0 && (i as usize) < s.dims[0] && (j as usize) < s.dims[1] {
                    let v = s.speed[i as usize + s.dims[0] * j as usize];
                    match speed_range {
                        Some([a, b]) if v.is_finite() => {
                            viridis(if b > a { (v - a) / (b - a) } else { 0.5 })
                        }
                        _ => NAN_GREY,
                    }
                } else {
                    BACKGROUND
                }
            } else {
                BACKGROUND
            };
            canvas.set(i64::from(col), i64::from(row), colour);
        }
    }

    // --- bonds, then spheres (far to near along the view normal)
    let to_px = |p: DVec3| {
        [
            (p[axes[0]] - left_top[0]) / pixel_size,
            (left_top[1] - p[axes[1]]) / pixel_size,
        ]
    };
    let scene_canvas_h = canvas.h;
    canvas.h = scene_h; // keep spheres out of the legend strip
    for &[i, j] in &frame.bonds {
        let (i, j) = (i as usize, j as usize);
        let r_px = frame.radius[i].min(frame.radius[j]) / pixel_size;
        let half = (0.125 * r_px).clamp(0.71, 2.0);
        canvas.line(
            to_px(frame.position[i]),
            to_px(frame.position[j]),
            half,
            BOND_COLOUR,
        );
        report.bonds_drawn += 1;
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| {
        frame.position[a][normal_axis].total_cmp(&frame.position[b][normal_axis])
    });
    for k in order {
        let r_px = frame.radius[k] / pixel_size;
        let rim = if r_px >= 3.0 {
            (0.15 * r_px).clamp(1.0, 3.0)
        } else {
            0.0
        };
        canvas.disc(
            to_px(frame.position[k]),
            r_px,
            rim,
            rod_colour(frame.rod[k]),
        );
        report.spheres_drawn += 1;
    }
    canvas.h = scene_canvas_h;

    // --- legend: colour bar (left half), scale bar (right half)
    let target = 0.25 * ext_u;
    let bar_len = nice_below(target);
    report.scale_bar_um = bar_len * 1e6;
    report.scale_bar_px = (bar_len / pixel_size).round() as u32;
    if options.legend {
        let m = 2 * font;
        let y_bar = i64::from(scene_h) + m;
        let y_text = y_bar + 5 * font;
        let wi = i64::from(w);
        if let Some([a, b]) = speed_range {
            let x0 = m;
            let x1 = (wi * 45 / 100).max(x0 + 2);
            for x in x0..x1 {
                let t = (x - x0) as f64 / ((x1 - x0 - 1).max(1)) as f64;
                canvas.fill_rect(x, y_bar, 1, 4 * font, viridis(t));
            }
            canvas.text(x0, y_text, font, &speed_label(a), TEXT_COLOUR);
            let max_label = format!("{} m/s", speed_label(b));
            canvas.text(
                x1 - text_width(&max_label, font),
                y_text,
                font,
                &max_label,
                TEXT_COLOUR,
            );
        }
        let x0 = wi * 55 / 100;
        canvas.fill_rect(
            x0,
            y_bar + font,
            i64::from(report.scale_bar_px),
            2 * font,
            TEXT_COLOUR,
        );
        canvas.text(
            x0,
            y_text,
            font,
            &length_label(report.scale_bar_um),
            TEXT_COLOUR,
        );
    }

    // --- PNG
    let file = File::create(path).map_err(|source| RenderError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let png_err = |source| RenderError::Png {
        path: path.to_path_buf(),
        source,
    };
    let mut encoder = png::Encoder::new(BufWriter::new(file), w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(png_err)?;
    writer.write_image_data(&canvas.data).map_err(png_err)?;
    writer.finish().map_err(png_err)?;
    Ok(report)
}

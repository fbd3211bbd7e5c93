//! PNG render of a frame in the constricted channel: decoded back with the `png` crate, the
//! sphere centres carry their rod's colour, wall pixels are grey, fluid pixels show the
//! colormap of their cell's speed, NaN cells are the NaN grey, and the legend is drawn.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use geometry::{ConstrictionSpec, Geometry};
use glam::DVec3;
use io_mcap::render::{
    BACKGROUND, NAN_GREY, RenderError, RenderOptions, TEXT_COLOUR, WALL_GREY, render_png,
    rod_colour, viridis,
};
use io_mcap::{FluidSlice, SphereFrame, StaticScene};

const UM: f64 = 1e-6;

fn channel() -> (StaticScene, ConstrictionSpec) {
    let spec = ConstrictionSpec {
        length: 1000.0 * UM,
        width: 200.0 * UM,
        height: 20.0 * UM,
        throat_width: 50.0 * UM,
        throat_length: 100.0 * UM,
        taper_length: 150.0 * UM,
        throat_x: 500.0 * UM,
    };
    let g = Geometry::constricted_channel(&spec).unwrap();
    let scene = StaticScene {
        domain_min: DVec3::new(0.0, -100.0 * UM, 0.0),
        domain_max: DVec3::new(1000.0 * UM, 100.0 * UM, 20.0 * UM),
        walls: g.walls,
    };
    (scene, spec)
}

/// Speed 1 mm/s × (1 + x/L)(1 + y/W) on 10 µm cells at z = 10 µm; NaN in solid cells and in
/// the one fluid cell (10, 10).
fn slice(scene: &StaticScene) -> FluidSlice {
    let geo = Geometry {
        walls: scene.walls.clone(),
    };
    let dims = [100, 20];
    let origin = DVec3::new(5.0 * UM, -95.0 * UM, 10.0 * UM);
    let mut s = FluidSlice {
        time: 1e-3,
        step: 10,
        normal_axis: 2,
        origin,
        cell_size: [10.0 * UM, 10.0 * UM],
        dims,
        ..Default::default()
    };
    for j in 0..dims[1] {
        for i in 0..dims[0] {
            let p = origin + DVec3::new(i as f64, j as f64, 0.0) * 10.0 * UM;
            let v = 1e-3 * (1.0 + p.x / (1000.0 * UM)) * (1.0 + p.y / (200.0 * UM));
            let nan = geo.is_solid(p) || (i, j) == (10, 10);
            let v = if nan { f64::NAN } else { v };
            s.speed.push(v);
            s.velocity.push(DVec3::new(v, 0.0, 0.0));
            s.pressure.push(if nan { f64::NAN } else { 1.0 });
        }
    }
    s
}

/// Rod 0 at y = −50 µm, rod 1 at y = +50 µm, four 8 µm spheres each, 20 µm apart.
fn frame() -> SphereFrame {
    let mut f = SphereFrame {
        time: 1e-3,
        step: 1000,
        ..Default::default()
    };
    for rod in 0..2u32 {
        for k in 0..4 {
            let i = f.id.len() as u32;
            f.id.push(u64::from(i));
            f.rod.push(rod);
            f.radius.push(8.0 * UM);
            let x0 = if rod == 0 { 100.0 } else { 300.0 };
            let y = if rod == 0 { -50.0 } else { 50.0 };
            f.position
                .push(DVec3::new(x0 + 20.0 * k as f64, y, 10.0) * UM);
            f.velocity.push(DVec3::ZERO);
            f.omega.push(DVec3::ZERO);
            f.orientation.push(glam::DQuat::IDENTITY);
            if k > 0 {
                f.bonds.push([i - 1, i]);
            }
        }
    }
    f
}

fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(BufReader::new(File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn pixel(img: &(u32, u32, Vec<u8>), col: u32, row: u32) -> [u8; 3] {
    let k = 3 * (row as usize * img.0 as usize + col as usize);
    [img.2[k], img.2[k + 1], img.2[k + 2]]
}

fn assert_colour(what: &str, reference: [u8; 3], measured: [u8; 3], tol: u8) {
    let ok = reference
        .iter()
        .zip(measured)
        .all(|(r, m)| r.abs_diff(m) <= tol);
    assert!(
        ok,
        "{what}: reference {reference:?} measured {measured:?} tolerance {tol} per channel"
    );
}

fn out(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn viridis_hits_the_published_samples() {
    assert_colour("viridis(0)", [0x44, 0x01, 0x54], viridis(0.0), 0);
    assert_colour("viridis(0.5)", [0x21, 0x91, 0x8c], viridis(0.5), 0);
    assert_colour("viridis(1)", [0xfd, 0xe7, 0x25], viridis(1.0), 0);
    // Halfway between the 0.9 and 1.0 samples (#bddf26, #fde725).
    assert_colour("viridis(0.95)", [221, 227, 38], viridis(0.95), 1);
    assert_colour("viridis(NaN)", NAN_GREY, viridis(f64::NAN), 0);
    assert_colour("viridis(-1) clamps", viridis(0.0), viridis(-1.0), 0);
}

#[test]
fn render_a_frame_in_the_channel() {
    let (scene, spec) = channel();
    let s = slice(&scene);
    let f = frame();
    let path = out("render_channel.png");
    let opts = RenderOptions {
        width_px: 600,
        ..Default::default()
    };
    let report = render_png(&f, Some(&s), &scene, &opts, &path).unwrap();
    println!("{report:#?}");
    let img = decode(&path);
    assert_eq!((img.0, img.1), (report.width_px, report.height_px));
    assert_eq!(report.width_px, 600);
    // 1000 µm × 200 µm at 600 px: 120 rows of picture.
    assert_eq!(report.scene_height_px, 120);
    assert!(report.height_px > report.scene_height_px);
    assert_eq!((report.spheres_drawn, report.bonds_drawn), (8, 6));
    assert_eq!(report.scale_bar_um, 200.0);
    assert_eq!(report.scale_bar_px, 120);
    println!("PNG: {} bytes", std::fs::metadata(&path).unwrap().len());

    // Sphere centres: the rod's colour, exactly.
    for k in 0..f.len() {
        let (c, r) = report.pixel_of(f.position[k]).unwrap();
        assert_colour(
            &format!("sphere {k} centre ({c}, {r})"),
            rod_colour(f.rod[k]),
            pixel(&img, c, r),
            0,
        );
    }

    // Inside a tooth at the throat: wall grey.
    let geo = Geometry {
        walls: scene.walls.clone(),
    };
    for y in [-60.0, 60.0] {
        let p = DVec3::new(spec.throat_x, y * UM, 10.0 * UM);
        let (c, r) = report.pixel_of(p).unwrap();
        assert!(geo.signed_distance(report.pixel_centre(c, r)) < 0.0);
        assert_colour(
            &format!("tooth at y = {y} µm"),
            WALL_GREY,
            pixel(&img, c, r),
            0,
        );
    }
    assert!(report.wall_pixels > 0);

    // Fluid pixels: the colormap of their cell's speed; the ends of the range exactly the first
    // and last viridis samples.
    let [vmin, vmax] = report.speed_range.unwrap();
    let finite: Vec<f64> = s.speed.iter().copied().filter(|v| v.is_finite()).collect();
    assert_eq!(vmin, finite.iter().copied().fold(f64::INFINITY, f64::min));
    assert_eq!(
        vmax,
        finite.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    );
    let cell_centre = |i: usize, j: usize| {
        s.origin + DVec3::new(i as f64 * s.cell_size[0], j as f64 * s.cell_size[1], 0.0)
    };
    let checks = [
        ("min-speed cell (0, 0)", 0, 0, Some([0x44, 0x01, 0x54])),
        ("max-speed cell (99, 19)", 99, 19, Some([0xfd, 0xe7, 0x25])),
        ("cell (70, 8)", 70, 8, None),
        ("cell (20, 15)", 20, 15, None),
    ];
    for (what, i, j, published) in checks {
        let v = s.speed[i + s.dims[0] * j];
        assert!(v.is_finite());
        let (c, r) = report.pixel_of(cell_centre(i, j)).unwrap();
        let measured = pixel(&img, c, r);
        assert_colour(what, viridis((v - vmin) / (vmax - vmin)), measured, 0);
        if let Some(reference) = published {
            assert_colour(
                &format!("{what} vs published viridis"),
                reference,
                measured,
                0,
            );
        }
    }
    // The NaN fluid cell (10, 10): NaN grey.
    let (c, r) = report.pixel_of(cell_centre(10, 10)).unwrap();
    assert_colour("NaN cell (10, 10)", NAN_GREY, pixel(&img, c, r), 0);

    // Legend strip: colour bar ends and black text / scale bar present.
    let legend: Vec<[u8; 3]> = (report.scene_height_px..report.height_px)
        .flat_map(|r| (0..report.width_px).map(move |c| (c, r)))
        .map(|(c, r)| pixel(&img, c, r))
        .collect();
    for (what, colour) in [
        ("colour bar min", viridis(0.0)),
        ("colour bar max", viridis(1.0)),
        ("text / scale bar", TEXT_COLOUR),
        ("background", BACKGROUND),
    ] {
        assert!(
            legend.contains(&colour),
            "legend has no {what} pixel {colour:?}"
        );
    }
}

#[test]
fn render_without_a_slice() {
    let (scene, spec) = channel();
    let path = out("render_no_slice.png");
    let report = render_png(&frame(), None, &scene, &RenderOptions::default(), &path).unwrap();
    assert_eq!(report.width_px, 1200);
    assert_eq!(report.speed_range, None);
    assert_eq!(report.normal_axis, 2);
    assert_eq!(report.plane_position, 10.0 * UM);
    let img = decode(&path);
    let (c, r) = report.pixel_of(DVec3::new(800.0, 0.0, 10.0) * UM).unwrap();
    assert_colour("fluid without a slice", BACKGROUND, pixel(&img, c, r), 0);
    let (c, r) = report
        .pixel_of(DVec3::new(spec.throat_x, 80.0 * UM, 10.0 * UM))
        .unwrap();
    assert_colour("tooth", WALL_GREY, pixel(&img, c, r), 0);
}

#[test]
fn render_errors_name_the_path() {
    let (scene, _) = channel();
    let path = out("render_bad.png");
    let mut f = frame();
    f.radius.pop();
    match render_png(&f, None, &scene, &RenderOptions::default(), &path) {
        Err(RenderError::Invalid { path: p, reason }) => {
            assert_eq!(p, path);
            assert!(reason.contains("`radius` has 7 entries"), "{reason}");
        }
        other => panic!("expected Invalid, got {other:?}"),
    }
    let opts = RenderOptions {
        width_px: 4,
        ..Default::default()
    };
    assert!(render_png(&frame(), None, &scene, &opts, &path).is_err());
    let mut s = slice(&scene);
    s.speed.pop();
    let err = render_png(&frame(), Some(&s), &scene, &RenderOptions::default(), &path).unwrap_err();
    assert!(err.to_string().contains("render_bad.png"), "{err}");
    let bad_dir = out("no_such_dir").join("x.png");
    assert!(matches!(
        render_png(&frame(), None, &scene, &RenderOptions::default(), &bad_dir),
        Err(RenderError::Io { .. })
    ));
}

//! Sand shapes: analytic shape statistics, STL round trips, the bad-STL corpus, bubble-packing
//! convergence and sphere counts, the template cache and thread determinism.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use sandrubber::engine::clump::{mass_properties, InertiaRule};
use sandrubber::shape::bubble::{bubble_pack, BubbleParams};
use sandrubber::shape::library::template_from_mesh;
use sandrubber::shape::procedural::{self, ellipsoid, icosphere, GrainParams};
use sandrubber::shape::stats::shape_stats;
use sandrubber::shape::stl::{ascii_stl, parse_stl, read_stl, stl_bytes, write_stl};
use sandrubber::shape::{command, library, Mesh, ShapeError, ShapeSource, Template};

/// A fresh empty directory under the system temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let d =
            std::env::temp_dir().join(format!("sandrubber-shapes-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        TempDir(d)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn cube() -> Mesh {
    let vertices = (0..8)
        .map(|i| Vector3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64))
        .collect();
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let triangles = quads
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .collect();
    Mesh {
        vertices,
        triangles,
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

// ---------------------------------------------------------------------------------------------
// Shape statistics against analytic values
// ---------------------------------------------------------------------------------------------

#[test]
fn cube_statistics_are_exact() {
    let m = cube();
    m.validate("cube").unwrap();
    let s = shape_stats(&m, "cube").unwrap();
    // Exact polyhedron: only round-off of sums over 12 facets.
    let tol = 1e-12;
    assert!(rel(s.volume, 1.0) < tol);
    assert!(rel(s.area, 6.0) < tol);
    assert!(rel(s.equivalent_diameter, (6.0 / PI).cbrt()) < tol);
    // Covariance of the unit cube is 1/12 on every axis: semi-axes √(5/12).
    for a in s.semi_axes {
        assert!(rel(a, (5.0f64 / 12.0).sqrt()) < tol, "{a}");
    }
    assert!((s.elongation - 1.0).abs() < tol && (s.flatness - 1.0).abs() < tol);
    // Wadell sphericity of a cube: π^(1/3) 6^(2/3) / 6 = 0.80600...
    assert!(rel(s.sphericity, PI.cbrt() * 6f64.powf(2.0 / 3.0) / 6.0) < tol);
    assert!((s.convexity - 1.0).abs() < tol);
    for k in 0..3 {
        assert!(rel(s.centroid[k], 0.5) < tol);
    }
}

#[test]
fn sphere_and_ellipsoid_statistics_approach_the_analytic_values() {
    // An icosphere of 10242 vertices lies inside the sphere by at most e²/(8R) with e ≈ 0.038 R:
    // volume and area fall short by ~1e-3 and ~7e-4. 2e-3 bounds both; an error in a formula
    // (a missing factor, a wrong 1/20) would be ≥ 10 %.
    let s = shape_stats(&icosphere(5), "sphere").unwrap();
    assert!(rel(s.volume, 4.0 / 3.0 * PI) < 2e-3, "{}", s.volume);
    assert!(rel(s.area, 4.0 * PI) < 2e-3, "{}", s.area);
    assert!((s.sphericity - 1.0).abs() < 2e-3, "{}", s.sphericity);
    assert!(
        (s.convexity - 1.0).abs() < 1e-9,
        "a convex polyhedron is its own hull"
    );
    for a in s.semi_axes {
        assert!(rel(a, 1.0) < 2e-3, "{a}");
    }

    let e = ellipsoid(3.0, 2.0, 1.0, 5);
    e.validate("ellipsoid").unwrap();
    let s = shape_stats(&e, "ellipsoid").unwrap();
    // Same inscribed-polyhedron deficit as the sphere (the map is linear): 2e-3.
    assert!(rel(s.volume, 4.0 / 3.0 * PI * 6.0) < 2e-3, "{}", s.volume);
    for (a, want) in s.semi_axes.iter().zip([3.0, 2.0, 1.0]) {
        assert!(rel(*a, want) < 2e-3, "{a} vs {want}");
    }
    assert!(rel(s.elongation, 2.0 / 3.0) < 2e-3 && rel(s.flatness, 0.5) < 2e-3);
    // The long axis is x.
    assert!(s.axes[0][0].abs() > 1.0 - 1e-9, "{:?}", s.axes[0]);
    assert!((s.convexity - 1.0).abs() < 1e-9);
}

#[test]
fn a_dented_body_has_convexity_below_one() {
    // Every other vertex of an icosphere pulled in to 0.8: the hull is unchanged at most
    // vertices, the volume is smaller.
    let m = icosphere(2).map(|v| v * 1.0);
    let dented = Mesh {
        vertices: m
            .vertices
            .iter()
            .enumerate()
            .map(|(i, v)| if i % 2 == 0 { v * 0.8 } else { *v })
            .collect(),
        triangles: m.triangles.clone(),
    };
    dented.validate("dented").unwrap();
    let s = shape_stats(&dented, "dented").unwrap();
    assert!(s.convexity < 0.97 && s.convexity > 0.5, "{}", s.convexity);
    assert!(s.hull_volume > s.volume);
}

// ---------------------------------------------------------------------------------------------
// STL round trips
// ---------------------------------------------------------------------------------------------

fn sample_grain() -> Mesh {
    procedural::grain(&mut Pcg64::seed_from_u64(3), &GrainParams::default())
}

#[test]
fn binary_and_ascii_round_trips_keep_the_mesh() {
    let m = sample_grain();
    let check = |r: &Mesh| {
        // Welding gives every corner back exactly once; facets keep their order and corners.
        assert_eq!(r.vertices.len(), m.vertices.len());
        assert_eq!(r.triangles.len(), m.triangles.len());
        for t in 0..m.triangles.len() {
            for (a, b) in r.corners(t).iter().zip(m.corners(t).iter()) {
                // f32 storage in mm of coordinates up to ~1.5 mm: 6e-8 relative, 1e-10 m
                // absolute; 1e-9 m is ten times that.
                assert!((a - b).norm() < 1e-9, "facet {t}: {a} vs {b}");
            }
        }
    };
    let bin = stl_bytes(&m, 1e-3, "solid-looking header of a binary file");
    check(&parse_stl(&bin, "bin").unwrap().map(|v| v * 1e-3));
    let text = ascii_stl(&m, 1e-3, "grain");
    check(
        &parse_stl(text.as_bytes(), "ascii")
            .unwrap()
            .map(|v| v * 1e-3),
    );

    let d = TempDir::new("roundtrip");
    let p = d.0.join("grain.stl");
    write_stl(&p, &m, 1e-3, "grain in mm").unwrap();
    check(&read_stl(&p, 1e-3).unwrap());
    // The same file read as metres is a thousand times larger.
    let big = read_stl(&p, 1.0).unwrap();
    assert!(rel(big.signed_volume(), m.signed_volume() * 1e9) < 1e-5);
}

#[test]
fn shipped_example_stls_are_valid_millimetre_grains() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shapes");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "stl"))
        .collect();
    files.sort();
    assert_eq!(files.len(), procedural::EXAMPLE_COUNT, "{files:?}");
    let regenerated = procedural::examples();
    for (f, m) in files.iter().zip(&regenerated) {
        let mesh = read_stl(f, 1e-3).unwrap();
        let d = shape_stats(&mesh, "x").unwrap().equivalent_diameter;
        assert!(
            (0.9e-3..=2.1e-3).contains(&d),
            "{}: d_eq = {d}",
            f.display()
        );
        // The committed files are the generator's output (regenerate with the ignored test
        // `write_example_stls` if the generator changes).
        let bytes = std::fs::read(f).unwrap();
        assert_eq!(
            bytes,
            stl_bytes(m, 1e-3, &procedural::example_header(f)),
            "{}",
            f.display()
        );
    }
}

/// Rewrites `shapes/*.stl` from the generator: `cargo test --release --test shapes -- --ignored`.
#[test]
#[ignore]
fn write_example_stls() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shapes");
    std::fs::create_dir_all(&dir).unwrap();
    for (k, m) in procedural::examples().iter().enumerate() {
        let p = dir.join(format!("grain_{}.stl", k + 1));
        write_stl(&p, m, 1e-3, &procedural::example_header(&p)).unwrap();
    }
}

// ---------------------------------------------------------------------------------------------
// The bad-STL corpus: each file gives its own error, naming the file
// ---------------------------------------------------------------------------------------------

fn bad(name: &str) -> (ShapeError, String) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/bad_stl")
        .join(name);
    let e = read_stl(&p, 1e-3).expect_err(name);
    let msg = e.to_string();
    assert!(msg.contains(name), "message must name the file: {msg}");
    (e, msg)
}

#[test]
fn empty_file() {
    let (e, msg) = bad("empty.stl");
    assert!(matches!(e, ShapeError::Empty { .. }), "{msg}");
    assert!(msg.contains("empty"), "{msg}");
}

#[test]
fn truncated_binary() {
    let (e, msg) = bad("truncated.stl");
    assert!(
        matches!(
            e,
            ShapeError::Truncated {
                triangles: 4,
                expected: 284,
                actual: 204,
                ..
            }
        ),
        "{msg}"
    );
}

#[test]
fn nan_vertex() {
    let (e, msg) = bad("nan_vertex.stl");
    assert!(
        matches!(
            e,
            ShapeError::NonFinite {
                facet: 3,
                vertex: 2,
                ..
            }
        ),
        "{msg}"
    );
}

#[test]
fn open_mesh() {
    let (e, msg) = bad("open.stl");
    assert!(
        matches!(
            e,
            ShapeError::NotClosed {
                open: 3,
                shared: 0,
                ..
            }
        ),
        "{msg}"
    );
    assert!(msg.contains("3 open edge"), "{msg}");
}

#[test]
fn edge_shared_by_four_facets() {
    let (e, msg) = bad("non_manifold.stl");
    assert!(
        matches!(
            e,
            ShapeError::NotClosed {
                open: 0,
                shared: 1,
                ..
            }
        ),
        "{msg}"
    );
}

#[test]
fn flipped_triangle() {
    let (e, msg) = bad("flipped.stl");
    match e {
        ShapeError::Inconsistent { first, second, .. } => {
            assert!(
                first == 2 || second == 2,
                "facet 2 is the flipped one: {msg}"
            )
        }
        _ => panic!("{msg}"),
    }
}

#[test]
fn inside_out() {
    let (e, msg) = bad("inside_out.stl");
    assert!(matches!(e, ShapeError::NonPositiveVolume { .. }), "{msg}");
    assert!(msg.contains("inside out"), "{msg}");
}

#[test]
fn degenerate_triangle() {
    let (e, msg) = bad("degenerate.stl");
    assert!(
        matches!(e, ShapeError::Degenerate { facet: 4, .. }),
        "{msg}"
    );
}

#[test]
fn text_garbage() {
    let (e, msg) = bad("garbage.stl");
    assert!(matches!(e, ShapeError::Parse { line: 1, .. }), "{msg}");
    assert!(msg.contains("not an STL"), "{msg}");
}

#[test]
fn ascii_syntax_error() {
    let (e, msg) = bad("syntax_error.stl");
    // Facet 2 starts on line 9 (line 1 is "solid", each facet takes 7 lines).
    assert!(matches!(e, ShapeError::Parse { line: 9, .. }), "{msg}");
    assert!(msg.contains("facet 2"), "{msg}");
}

#[test]
fn two_shells() {
    let (e, msg) = bad("two_shells.stl");
    assert!(
        matches!(e, ShapeError::Disconnected { shells: 2, .. }),
        "{msg}"
    );
}

#[test]
fn missing_file_names_the_file() {
    let e = read_stl(Path::new("no/such/grain.stl"), 1e-3).unwrap_err();
    assert!(matches!(e, ShapeError::Read { .. }), "{e}");
    assert!(e.to_string().contains("no/such/grain.stl"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// Bubble packing
// ---------------------------------------------------------------------------------------------

#[test]
fn sphere_packs_into_one_sphere_of_its_radius() {
    let r0 = 0.7e-3;
    let m = icosphere(3).map(|v| v * r0);
    let t = template_from_mesh("sphere", &m, BubbleParams::new(0.55, 140.0).unwrap(), "s").unwrap();
    assert_eq!(t.spheres.len(), 1);
    // Dimensionless radius 1/2 (equivalent diameter 1). The mesh's equivalent radius is 0.3 %
    // below its vertex radius (facets inside the sphere) and the packed sphere is within 0.15 %
    // of the vertex radius (see the bubble module docs): 1 % brackets both.
    assert!((t.spheres[0].1 - 0.5).abs() < 5e-3, "{}", t.spheres[0].1);
    assert!(t.spheres[0].0.norm() < 5e-3);
    assert!(t.volume_error.abs() < 0.02, "{}", t.volume_error);
    assert!(rel(t.source_diameter, 2.0 * r0) < 5e-3);
}

#[test]
fn ellipsoid_converges_to_its_volume_as_distance_rises() {
    let m = ellipsoid(1.0, 0.8, 0.6, 3);
    let v_mesh = m.signed_volume();
    // The union volume at 32 angular nodes is within ~1e-3 of the converged value for these
    // clumps (the clump module's measured errors at 64 nodes are ≤ 1e-4); the volume steps
    // tested below are ≥ 1e-2.
    let rule = InertiaRule::Union { angular_nodes: 32 };
    let mut last_n = 0;
    let mut errors = Vec::new();
    for d in [60.0, 100.0, 140.0, 160.0, 170.0] {
        let p = bubble_pack(&m, BubbleParams::new(0.3, d).unwrap(), "e").unwrap();
        let n = p.spheres.len();
        assert!(
            n >= last_n,
            "sphere count must not fall: {last_n} then {n} at {d}°"
        );
        last_n = n;
        let v = mass_properties(&p.spheres, 1.0, rule).volume;
        errors.push(((v - v_mesh) / v_mesh, n));
    }
    eprintln!(
        "ellipsoid (1, 0.8, 0.6), ratio 0.3: (volume error, spheres) at 60..170°: {errors:?}"
    );
    for w in errors.windows(2) {
        // Monotone up to the quadrature noise (1e-3).
        assert!(w[1].0.abs() <= w[0].0.abs() + 1e-3, "{errors:?}");
    }
    let (first, last) = (errors[0].0, errors[errors.len() - 1].0);
    assert!(first < -0.05, "a coarse clump loses volume: {first}");
    assert!(last.abs() < 0.03, "at 170° within 3 % of the mesh: {last}");
}

#[test]
fn smaller_ratio_never_gives_fewer_spheres() {
    let m = sample_grain();
    let mut last = 0;
    for ratio in [0.9, 0.7, 0.55, 0.4] {
        let n = bubble_pack(&m, BubbleParams::new(ratio, 140.0).unwrap(), "g")
            .unwrap()
            .spheres
            .len();
        assert!(n >= last, "ratio {ratio}: {n} < {last}");
        last = n;
    }
}

#[test]
fn bad_parameters_are_refused_by_name() {
    let src = ShapeSource::Procedural { count: 1, seed: 1 };
    for (ratio, distance, name) in [
        (0.0, 140.0, "ratio"),
        (1.5, 140.0, "ratio"),
        (0.55, 180.0, "distance"),
        (0.55, f64::NAN, "distance"),
    ] {
        let e = library(&src, ratio, distance, None).unwrap_err();
        assert!(
            matches!(&e, ShapeError::Parameter { name: n, .. } if n == name),
            "{e}"
        );
    }
    let e = library(
        &ShapeSource::Procedural { count: 0, seed: 1 },
        0.55,
        140.0,
        None,
    )
    .unwrap_err();
    assert!(e.to_string().contains("count"), "{e}");
    let e = library(
        &ShapeSource::Stl {
            files: vec!["shapes/grain_1.stl".into()],
            scale: -1.0,
        },
        0.55,
        140.0,
        None,
    )
    .unwrap_err();
    assert!(e.to_string().contains("scale"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// The template library: typical sphere counts, cache, determinism
// ---------------------------------------------------------------------------------------------

fn counts(t: &[Template]) -> Vec<usize> {
    let mut c: Vec<usize> = t.iter().map(|t| t.spheres.len()).collect();
    c.sort_unstable();
    c
}

#[test]
fn typical_procedural_grain_packs_into_about_25_spheres() {
    let lib = library(
        &ShapeSource::Procedural { count: 24, seed: 1 },
        0.55,
        140.0,
        None,
    )
    .unwrap();
    let c = counts(&lib);
    let mean = c.iter().sum::<usize>() as f64 / c.len() as f64;
    let median = c[c.len() / 2];
    eprintln!("sphere counts at 0.55/140: {c:?}, mean {mean:.1}");
    // The paper's figure is "about 25"; over 50 grains we measured mean 23.4, median 23. The
    // band 18–32 is wide enough for sampling over 24 grains (standard deviation of the mean ≈ 1.3)
    // and catches a factor-of-two change of the packing rule (≈ 50 or ≈ 13).
    assert!((18.0..=32.0).contains(&mean), "mean {mean}");
    assert!((18..=32).contains(&median), "median {median}");
    for t in &lib {
        // Dimensionless frame: equivalent diameter 1, centroid at the origin.
        assert!(rel(t.stats.equivalent_diameter, 1.0) < 1e-9);
        assert!(t.stats.centroid.iter().all(|x| x.abs() < 1e-9));
        assert!((0.9e-3..=2.1e-3).contains(&t.source_diameter));
        // Inscribed spheres: the clump is smaller than the mesh, by less than a third.
        assert!(
            t.volume_error < 0.01 && t.volume_error > -0.35,
            "{}",
            t.volume_error
        );
        assert!(t.surface_error_mean < 0.1 && t.surface_error_max < 0.6);
        assert!(t
            .spheres
            .iter()
            .all(|s| s.1 >= 0.55 * t.spheres[0].1 * (1.0 - 1e-12)));
    }
}

#[test]
fn cache_returns_identical_templates_and_survives_corruption() {
    let d = TempDir::new("cache");
    let src = ShapeSource::Procedural { count: 3, seed: 11 };
    let cold = library(&src, 0.55, 140.0, Some(&d.0)).unwrap();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&d.0)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert_eq!(files.len(), 3, "one cache file per template");
    let warm = library(&src, 0.55, 140.0, Some(&d.0)).unwrap();
    assert!(cold == warm, "cache hit differs");
    // A cached template is what is returned: doctor one and see it come back.
    let text = std::fs::read_to_string(&files[0]).unwrap();
    let doctored = text.replacen("\"grain_", "\"GRAIN_", 1);
    std::fs::write(&files[0], doctored).unwrap();
    let hit = library(&src, 0.55, 140.0, Some(&d.0)).unwrap();
    assert!(
        hit.iter().any(|t| t.name.starts_with("GRAIN_")),
        "cache was not read"
    );
    // Corrupt entries (truncated, garbage) are rebuilt, not fatal.
    std::fs::write(&files[0], &text[..text.len() / 2]).unwrap();
    std::fs::write(&files[1], "not json").unwrap();
    let rebuilt = library(&src, 0.55, 140.0, Some(&d.0)).unwrap();
    assert!(cold == rebuilt, "rebuilt entries differ");
    assert_eq!(
        std::fs::read_to_string(&files[0]).unwrap(),
        text,
        "entry rewritten"
    );
    // Other parameters are other entries.
    let other = library(&src, 0.55, 150.0, Some(&d.0)).unwrap();
    assert!(cold != other);
    assert_eq!(std::fs::read_dir(&d.0).unwrap().count(), 6);
}

#[test]
fn library_is_the_same_on_one_and_two_threads() {
    let src = ShapeSource::Procedural { count: 6, seed: 5 };
    let run = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(|| library(&src, 0.55, 140.0, None).unwrap())
    };
    let (a, b) = (run(1), run(2));
    assert!(a == b, "1 and 2 threads differ");
}

#[test]
fn stl_library_from_the_shipped_examples() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shapes");
    let files: Vec<PathBuf> = (1..=2)
        .map(|k| dir.join(format!("grain_{k}.stl")))
        .collect();
    let lib = library(
        &ShapeSource::Stl {
            files: files.clone(),
            scale: 1e-3,
        },
        0.55,
        140.0,
        None,
    )
    .unwrap();
    assert_eq!(lib[0].name, "grain_1");
    assert_eq!(lib.len(), 2);
    // A bad file among good ones is reported by name.
    let mut with_bad = files;
    with_bad.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_stl/open.stl"));
    let e = library(
        &ShapeSource::Stl {
            files: with_bad,
            scale: 1e-3,
        },
        0.55,
        140.0,
        None,
    )
    .unwrap_err();
    assert!(e.to_string().contains("open.stl"), "{e}");
}

#[test]
fn shapes_command_writes_its_files() {
    let d = TempDir::new("command");
    let o = command::Options {
        source: ShapeSource::Procedural { count: 3, seed: 2 },
        ratio: 0.55,
        distance: 140.0,
        cache_dir: None,
        out: d.0.join("out"),
    };
    let r = command::run(&o).unwrap();
    for f in [
        "shapes.csv",
        "templates.json",
        "meshes.vtp",
        "clumps.vtu",
        "shapes.pvd",
        "sphere_counts.png",
    ] {
        assert!(o.out.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(o.out.join("shapes.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "header and one row per template");
    assert!(r.table.contains("3 templates"), "{}", r.table);
    let back: Vec<Template> =
        serde_json::from_slice(&std::fs::read(o.out.join("templates.json")).unwrap()).unwrap();
    assert!(back == r.templates, "templates.json does not read back");
}

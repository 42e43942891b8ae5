//! Writes a small ParaView series (3 times × spheres, contacts, walls, fibres, clumps; the
//! contact and clump sets of the second time are empty) and checks it with the real VTK readers through
//! `tests/check_vtk.py` when `/usr/bin/python3` has the `vtk` module (python3-vtk9), and always
//! with a Rust-side parse (vtkio's XML reader and a scan of the .pvd).

use std::path::{Path, PathBuf};
use std::process::Command;

use sandrubber::io::vtk::{write_lines_vtp, write_points_vtu, write_polys_vtp, Field, PvdSeries};
use serde_json::Value;

const PYTHON: &str = "/usr/bin/python3";

/// Physical times; the middle one needs all 17 significant digits to round-trip.
const TIMES: [f64; 3] = [0.0, 1.0e-3 / 3.0, 2.5e-3];

/// What one file should contain.
#[derive(Debug, Clone)]
struct Expect {
    time_index: usize,
    part: u32,
    name: &'static str,
    file: String,
    points: usize,
    cells: usize,
    point_arrays: Vec<(&'static str, u32)>,
    cell_arrays: Vec<(&'static str, u32)>,
}

fn out_dir() -> PathBuf {
    let dir =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("vtk_output-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes the series and returns what each file should hold.
fn write_series(dir: &Path) -> (PathBuf, Vec<Expect>) {
    let pvd_path = dir.join("series.pvd");
    let mut pvd = PvdSeries::new(&pvd_path);
    let mut expect = Vec::new();
    for (k, &t) in TIMES.iter().enumerate() {
        // Spheres: 4, 5, 6 of them in a row.
        let n = 4 + k;
        let centres: Vec<[f64; 3]> = (0..n)
            .map(|i| [i as f64 * 1.0e-3, k as f64 * 1.0e-4, 0.0])
            .collect();
        let file = format!("spheres_{k:06}.vtu");
        write_points_vtu(
            &dir.join(&file),
            &centres,
            &[
                Field::scalar(
                    "radius",
                    (0..n).map(|i| 5.0e-4 + i as f64 * 1.0e-5).collect(),
                ),
                Field::vector(
                    "velocity",
                    (0..n).map(|i| [k as f64, i as f64, 0.0]).collect(),
                ),
                Field::int("id", (0..n as i64).collect()),
            ],
        )
        .unwrap();
        pvd.add(t, 0, "spheres", &file);
        expect.push(Expect {
            time_index: k,
            part: 0,
            name: "spheres",
            file,
            points: n,
            cells: n,
            point_arrays: vec![("radius", 1), ("velocity", 3), ("id", 1)],
            cell_arrays: vec![],
        });

        // Contacts: a chain between neighbours; none at the second time.
        let lines: Vec<Vec<u32>> = if k == 1 {
            vec![]
        } else {
            (0..n as u32 - 1).map(|i| vec![i, i + 1]).collect()
        };
        let points = if k == 1 { vec![] } else { centres.clone() };
        let m = lines.len();
        let file = format!("contacts_{k:06}.vtp");
        write_lines_vtp(
            &dir.join(&file),
            &points,
            &lines,
            &[],
            &[
                Field::scalar("normal_force", (0..m).map(|i| 1.0 + i as f64).collect()),
                Field::vector("force", (0..m).map(|i| [i as f64, 0.0, -1.0]).collect()),
            ],
        )
        .unwrap();
        pvd.add(t, 1, "contacts", &file);
        expect.push(Expect {
            time_index: k,
            part: 1,
            name: "contacts",
            file,
            points: points.len(),
            cells: m,
            point_arrays: vec![],
            cell_arrays: vec![("normal_force", 1), ("force", 3)],
        });

        // Walls: a bottom plane (one quad) and a cylinder of 8 quads.
        let mut wall_points = vec![
            [-0.01, -0.01, 0.0],
            [0.01, -0.01, 0.0],
            [0.01, 0.01, 0.0],
            [-0.01, 0.01, 0.0],
        ];
        let segments = 8u32;
        for j in 0..segments {
            let phi = std::f64::consts::TAU * f64::from(j) / f64::from(segments);
            let (x, y) = (0.01 * phi.cos(), 0.01 * phi.sin());
            wall_points.push([x, y, 0.0]);
            wall_points.push([x, y, 0.02 + k as f64 * 1.0e-4]);
        }
        let mut polys = vec![vec![0, 1, 2, 3]];
        for j in 0..segments {
            let a = 4 + 2 * j;
            let b = 4 + 2 * ((j + 1) % segments);
            polys.push(vec![a, b, b + 1, a + 1]);
        }
        let file = format!("walls_{k:06}.vtp");
        write_polys_vtp(
            &dir.join(&file),
            &wall_points,
            &polys,
            &[
                Field::int(
                    "wall_id",
                    std::iter::once(0)
                        .chain(std::iter::repeat_n(1, 8))
                        .collect(),
                ),
                Field::vector("wall_force", vec![[0.0, 0.0, k as f64]; polys.len()]),
            ],
        )
        .unwrap();
        pvd.add(t, 2, "walls", &file);
        expect.push(Expect {
            time_index: k,
            part: 2,
            name: "walls",
            file,
            points: wall_points.len(),
            cells: polys.len(),
            point_arrays: vec![],
            cell_arrays: vec![("wall_id", 1), ("wall_force", 3)],
        });

        // Fibres: n-point polylines with a per-point and a per-fibre field.
        let fibre_points: Vec<[f64; 3]> = (0..8)
            .map(|i| [i as f64 * 5.0e-4, 2.0e-3, k as f64 * 1.0e-4])
            .collect();
        let fibres = vec![vec![0, 1, 2, 3, 4], vec![5, 6, 7]];
        let file = format!("fibres_{k:06}.vtp");
        write_lines_vtp(
            &dir.join(&file),
            &fibre_points,
            &fibres,
            &[Field::scalar("bond_strain", vec![1.0e-3; 8])],
            &[Field::int("fibre_id", vec![0, 1])],
        )
        .unwrap();
        pvd.add(t, 3, "fibres", &file);
        expect.push(Expect {
            time_index: k,
            part: 3,
            name: "fibres",
            file,
            points: 8,
            cells: 2,
            point_arrays: vec![("bond_strain", 1)],
            cell_arrays: vec![("fibre_id", 1)],
        });

        // Clump centres as vertices; none at the second time (the hand-written empty .vtu).
        let clumps: Vec<[f64; 3]> = if k == 1 {
            vec![]
        } else {
            vec![[0.5e-3, 0.0, 0.0], [2.5e-3, 0.0, 0.0]]
        };
        let c = clumps.len();
        let file = format!("clumps_{k:06}.vtu");
        write_points_vtu(
            &dir.join(&file),
            &clumps,
            &[
                Field::int("clump_id", (0..c as i64).collect()),
                Field::scalar("mass", vec![2.0e-6; c]),
                Field::vector("angular_velocity", vec![[0.0, 0.0, 1.0]; c]),
            ],
        )
        .unwrap();
        pvd.add(t, 4, "clumps", &file);
        expect.push(Expect {
            time_index: k,
            part: 4,
            name: "clumps",
            file,
            points: c,
            cells: c,
            point_arrays: vec![("clump_id", 1), ("mass", 1), ("angular_velocity", 3)],
            cell_arrays: vec![],
        });

        // Rewritten after every step: an interrupted run keeps a valid collection.
        pvd.write().unwrap();
        let text = std::fs::read_to_string(&pvd_path).unwrap();
        assert_eq!(text.matches("<DataSet ").count(), 5 * (k + 1), "{text}");
        assert!(text.trim_end().ends_with("</VTKFile>"), "{text}");
    }
    let mut leftovers: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    leftovers.sort();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    (pvd_path, expect)
}

fn python_has_vtk() -> bool {
    Command::new(PYTHON)
        .args(["-c", "import vtk"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

fn run_checker(pvd: &Path) -> (bool, Value, String) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/check_vtk.py");
    let out = Command::new(PYTHON).arg(&script).arg(pvd).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let json = serde_json::from_str(&stdout).unwrap_or(Value::Null);
    (out.status.success(), json, stderr)
}

fn names(arrays: &Value) -> Vec<(String, u64)> {
    arrays
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            (
                a["name"].as_str().unwrap().to_string(),
                a["components"].as_u64().unwrap(),
            )
        })
        .collect()
}

fn owned(v: &[(&str, u32)]) -> Vec<(String, u64)> {
    v.iter()
        .map(|(n, c)| (n.to_string(), u64::from(*c)))
        .collect()
}

/// Checks the checker's JSON against the expectations.
fn check_json(json: &Value, expect: &[Expect]) {
    let times: Vec<f64> = json["times"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_f64().unwrap())
        .collect();
    assert_eq!(times.len(), 3, "{json}");
    for (got, want) in times.iter().zip(TIMES) {
        // serde_json's float parser may be 1 ulp off; the exact check is in rust_side_parse.
        assert!(
            (got - want).abs() <= 1e-15 * want.abs(),
            "time {got} != {want}"
        );
    }
    let datasets = json["datasets"].as_array().unwrap();
    assert_eq!(datasets.len(), expect.len(), "{json}");
    for e in expect {
        let d = datasets
            .iter()
            .find(|d| d["file"] == e.file.as_str())
            .unwrap_or_else(|| panic!("{} missing from the checker output", e.file));
        let what = &e.file;
        assert_eq!(d["part"], e.part, "{what}");
        assert_eq!(d["name"], e.name, "{what}");
        let t = d["time"].as_f64().unwrap();
        assert!((t - TIMES[e.time_index]).abs() <= 1e-15 * t.abs(), "{what}");
        assert_eq!(d["points"].as_u64().unwrap() as usize, e.points, "{what}");
        assert_eq!(d["cells"].as_u64().unwrap() as usize, e.cells, "{what}");
        assert_eq!(names(&d["point_arrays"]), owned(&e.point_arrays), "{what}");
        assert_eq!(names(&d["cell_arrays"]), owned(&e.cell_arrays), "{what}");
        for a in d["point_arrays"]
            .as_array()
            .unwrap()
            .iter()
            .chain(d["cell_arrays"].as_array().unwrap())
        {
            let ty = a["type"].as_str().unwrap();
            assert!(
                ty == "double" || ty == "long long" || ty == "long" || ty == "vtkIdType",
                "{what}: {a}"
            );
        }
        if e.points > 0 {
            assert_eq!(
                d["point_type"], "double",
                "{what}: coordinates must be Float64"
            );
        }
        let expected_type = if e.file.ends_with(".vtu") {
            "vtkUnstructuredGrid"
        } else {
            "vtkPolyData"
        };
        assert_eq!(d["type"], expected_type, "{what}");
    }
}

/// Returns the value of attribute `key` in one XML tag's text.
fn attr<'a>(tag: &'a str, key: &str) -> Option<&'a str> {
    let start = tag.find(&format!(" {key}=\""))? + key.len() + 3;
    let end = start + tag[start..].find('"')?;
    Some(&tag[start..end])
}

/// The Rust-side check: the .pvd lists the expected entries with bit-exact times, and vtkio's
/// XML reader parses every file with the expected counts and arrays.
fn rust_side_parse(dir: &Path, pvd: &Path, expect: &[Expect]) {
    use vtkio::model::{Attribute, DataSet, Piece};

    let text = std::fs::read_to_string(pvd).unwrap();
    assert!(text.contains("<VTKFile type=\"Collection\""), "{text}");
    // Each tag's attributes, with the leading space `attr` looks for.
    let tags: Vec<String> = text
        .split("<DataSet")
        .skip(1)
        .map(|s| s[..s.find("/>").unwrap()].to_string())
        .collect();
    assert_eq!(tags.len(), expect.len(), "{text}");
    let mut times = Vec::new();
    for e in expect {
        let tag = tags
            .iter()
            .find(|t| attr(t, "file") == Some(e.file.as_str()))
            .unwrap_or_else(|| panic!("{} missing from {text}", e.file));
        let t: f64 = attr(tag, "timestep").unwrap().parse().unwrap();
        assert_eq!(t.to_bits(), TIMES[e.time_index].to_bits(), "{tag}");
        assert_eq!(attr(tag, "part"), Some(e.part.to_string().as_str()));
        assert_eq!(attr(tag, "name"), Some(e.name));
        if !times.contains(&t) {
            times.push(t);
        }

        let vtk = vtkio::Vtk::import(dir.join(&e.file))
            .unwrap_or_else(|err| panic!("vtkio cannot read {}: {err}", e.file));
        let (points, cells, data) = match vtk.data {
            DataSet::UnstructuredGrid { pieces, .. } => match pieces.into_iter().next() {
                Some(Piece::Inline(p)) => (p.num_points(), p.cells.num_cells(), p.data),
                other => panic!("{}: unexpected piece {other:?}", e.file),
            },
            DataSet::PolyData { pieces, .. } => match pieces.into_iter().next() {
                Some(Piece::Inline(p)) => {
                    let cells = p.num_verts() + p.num_lines() + p.num_polys() + p.num_strips();
                    (p.num_points(), cells, p.data)
                }
                other => panic!("{}: unexpected piece {other:?}", e.file),
            },
            other => panic!("{}: unexpected data set {other:?}", e.file),
        };
        assert_eq!(points, e.points, "{}", e.file);
        assert_eq!(cells, e.cells, "{}", e.file);
        let arrays = |attrs: &[Attribute]| -> Vec<(String, u64)> {
            attrs
                .iter()
                .map(|a| match a {
                    Attribute::DataArray(d) => (d.name.clone(), d.num_comp() as u64),
                    Attribute::Field { name, .. } => (name.clone(), 0),
                })
                .collect()
        };
        assert_eq!(arrays(&data.point), owned(&e.point_arrays), "{}", e.file);
        assert_eq!(arrays(&data.cell), owned(&e.cell_arrays), "{}", e.file);
    }
    assert_eq!(times, TIMES.to_vec());
}

#[test]
fn series_reads_back_with_vtk() {
    let dir = out_dir();
    let (pvd, expect) = write_series(&dir);
    rust_side_parse(&dir, &pvd, &expect);

    if !python_has_vtk() {
        println!(
            "skipped: python3-vtk9 not installed, VTK checked only by the Rust-side XML parse"
        );
        return;
    }
    let (ok, json, stderr) = run_checker(&pvd);
    assert!(ok, "check_vtk.py failed:\n{stderr}\n{json}");
    assert_eq!(json["ok"], true, "{json}");
    check_json(&json, &expect);

    // The checker must reject a half-written file and an array of the wrong length.
    let truncated = std::fs::read(dir.join("spheres_000002.vtu")).unwrap();
    std::fs::write(dir.join("broken_a.vtu"), &truncated[..truncated.len() / 2]).unwrap();
    let good = std::fs::read_to_string(dir.join("fibres_000000.vtp")).unwrap();
    // bond_strain: 8 Float64 (64 bytes) -> 9 values (72 bytes), header and payload consistent.
    let mut nine = 72u64.to_le_bytes().to_vec();
    nine.extend(std::iter::repeat_n(1.0e-3f64.to_le_bytes(), 9).flatten());
    let b64 = base64_encode(&nine);
    let start = good.find("Name=\"bond_strain\"").unwrap();
    let open = start + good[start..].find('>').unwrap() + 1;
    let close = open + good[open..].find('<').unwrap();
    let bad = format!("{}{}{}", &good[..open], b64, &good[close..]);
    std::fs::write(dir.join("broken_b.vtp"), bad).unwrap();
    for (file, needle) in [
        ("broken_a.vtu", "VTK could not read it"),
        ("broken_b.vtp", "bond_strain"),
    ] {
        let broken = dir.join(format!("{file}.pvd"));
        let mut series = PvdSeries::new(&broken);
        series.add(0.0, 0, "broken", file);
        series.write().unwrap();
        let (ok, _json, stderr) = run_checker(&broken);
        assert!(!ok, "check_vtk.py accepted {file}");
        assert!(stderr.contains(needle), "{file}: {stderr}");
    }
    // SANDRUBBER_VTK_KEEP=1 keeps the series for a look in ParaView.
    if std::env::var_os("SANDRUBBER_VTK_KEEP").is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    } else {
        println!("series kept in {}", pvd.display());
    }
}

/// Standard base64 (for building a deliberately wrong array in the checker test).
fn base64_encode(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for i in 0..4 {
            if i <= chunk.len() {
                s.push(A[(n >> (18 - 6 * i)) as usize & 63] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

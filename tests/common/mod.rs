//! Helpers shared by the integration tests.

/// Six plane walls of material `mat` around the box `[0, side]² × [0, height]`, normals inwards.
pub fn box_walls(mat: &str, side: f64, height: f64) -> String {
    let mut s = String::new();
    for (name, point, normal) in [
        ("bottom", [0.0, 0.0, 0.0], [0, 0, 1]),
        ("top", [0.0, 0.0, height], [0, 0, -1]),
        ("xmin", [0.0, 0.0, 0.0], [1, 0, 0]),
        ("xmax", [side, 0.0, 0.0], [-1, 0, 0]),
        ("ymin", [0.0, 0.0, 0.0], [0, 1, 0]),
        ("ymax", [0.0, side, 0.0], [0, -1, 0]),
    ] {
        s += &format!(
            "[[wall]]\nname = \"{name}\"\nmaterial = \"{mat}\"\nshape = {{ kind = \"plane\", point = {point:?}, normal = {normal:?} }}\n"
        );
    }
    s
}

//! Walls: infinite planes, the inner surface of finite cylinders and flat rings, each fixed, moved at a
//! prescribed velocity, or servo-controlled towards a target force.

use super::Vec3;

/// Geometry of a wall.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum WallShape {
    /// Infinite plane through `point` with unit `normal` pointing into the granular domain.
    /// It acts as a half-space: a sphere whose centre has crossed behind it still gets the
    /// (large) overlap `r − (x − point)·normal` and is pushed back out.
    Plane { point: Vec3, normal: Vec3 },
    /// Inner surface of a finite cylinder: axis through `base` along unit `axis`, `radius`,
    /// extent `0 ≤ (x − base)·axis ≤ height`. A sphere whose centre lies in the extent touches
    /// the surface; one beyond an end, inside the radius, touches the end circle (the edge),
    /// which a sphere straddling the split plane of a shear box would otherwise pass through
    /// until its centre crossed the plane and met a sudden overlap of up to its radius.
    Cylinder {
        base: Vec3,
        axis: Vec3,
        radius: f64,
        height: f64,
    },
    /// Flat ring face (a washer seen from one side): centre `centre`, unit `normal` pointing into
    /// the granular domain, radii `inner < outer`. A sphere interacts while its centre lies in
    /// front of the face (`(x − centre)·normal ≥ 0`) and its distance from the axis is within
    /// `[inner, outer]`. A thin plate, not a half-space: a centre behind it is ignored. The rims of
    /// a split shear box carry one each so grains cannot escape through the gap the shear opens.
    Annulus {
        centre: Vec3,
        normal: Vec3,
        inner: f64,
        outer: f64,
    },
}

/// How a wall moves.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum WallMotion {
    Fixed,
    /// Constant prescribed velocity.
    Velocity(Vec3),
    /// Moves along `direction` (unit) to bring the force the spheres exert on it, measured along
    /// `-direction` (i.e. the push it receives), to `target` newtons:
    /// `v = clamp(gain·(target − measured), −max_speed, max_speed)·direction`.
    Servo {
        direction: Vec3,
        target: f64,
        gain: f64,
        max_speed: f64,
    },
}

/// One wall with its recorded loads.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Wall {
    pub name: String,
    pub shape: WallShape,
    pub motion: WallMotion,
    pub material: u16,
    /// Current velocity (set from the motion each step).
    pub vel: Vec3,
    /// Displacement since the start.
    pub displacement: Vec3,
    /// Force the spheres exert on the wall in the last step.
    pub force: Vec3,
    /// Moment of that force about the wall's reference point (plane point / cylinder base).
    pub moment: Vec3,
}

/// Geometry of a sphere–wall contact, or `None` when they do not touch (or, with `margin > 0`,
/// are not within `margin` of touching).
#[derive(Debug, Clone, Copy)]
pub struct WallGeom {
    /// Unit normal from the sphere centre towards the wall.
    pub normal: Vec3,
    /// Overlap (positive when touching).
    pub overlap: f64,
}

impl Wall {
    pub fn new(
        name: impl Into<String>,
        shape: WallShape,
        motion: WallMotion,
        material: u16,
    ) -> Self {
        let vel = match &motion {
            WallMotion::Velocity(v) => *v,
            _ => Vec3::zeros(),
        };
        Wall {
            name: name.into(),
            shape,
            motion,
            material,
            vel,
            displacement: Vec3::zeros(),
            force: Vec3::zeros(),
            moment: Vec3::zeros(),
        }
    }

    /// Reference point: plane point or cylinder base (moves with the wall).
    pub fn reference(&self) -> Vec3 {
        match &self.shape {
            WallShape::Plane { point, .. } => *point,
            WallShape::Cylinder { base, .. } => *base,
            WallShape::Annulus { centre, .. } => *centre,
        }
    }

    /// False only when a sphere at `x` of radius `r` cannot touch the wall after the sphere and
    /// the wall have moved by less than `margin` in all (the wall by translation): the test of
    /// the near list ([`crate::engine::world::World::update_lists`]).
    ///
    /// [`Self::geometry`] with `margin` is not such a test everywhere: its contact switches on
    /// across a face (a sphere crossing a rim annulus from behind, or reaching a ring's shell
    /// from outside beyond its end) with a finite overlap. Those pairs are kept here too, so
    /// a pair left out is at least `margin` from any contact.
    #[inline]
    pub fn may_touch(&self, x: &Vec3, r: f64, margin: f64) -> bool {
        let reach = r + margin;
        match &self.shape {
            WallShape::Plane { .. } => self.geometry(x, r, margin).is_some(),
            WallShape::Cylinder {
                base,
                axis,
                radius,
                height,
            } => {
                let q = x - base;
                let h = q.dot(axis);
                let rd = (q - axis * h).norm();
                (-reach..=height + reach).contains(&h) && rd > radius - reach
            }
            WallShape::Annulus {
                centre,
                normal,
                inner,
                outer,
            } => {
                let q = x - centre;
                let dist = q.dot(normal);
                let rd = (q - normal * dist).norm();
                dist.abs() < reach && rd > inner - margin && rd < outer + margin
            }
        }
    }

    /// Contact geometry with a sphere at `x` of radius `r`; pairs within `margin` of touching are
    /// reported too (negative overlap) so the caller can keep them in a Verlet list.
    ///
    /// The plane, a few operations, is inlined into its callers (the wall kernel among them);
    /// the curved shapes are not. With the three in one function the compiler kept it out of
    /// line, called for every wall pair from the kernel's AVX loop: 2 % of bench scenario A's
    /// samples under perf.
    #[inline(always)]
    pub fn geometry(&self, x: &Vec3, r: f64, margin: f64) -> Option<WallGeom> {
        match &self.shape {
            WallShape::Plane { point, normal } => plane_geometry(point, normal, x, r, margin),
            _ => self.curved_geometry(x, r, margin),
        }
    }

    /// [`Self::geometry`] of a cylinder or an annulus (and of a plane, which
    /// [`Self::geometry`] does not hand it).
    #[inline(never)]
    fn curved_geometry(&self, x: &Vec3, r: f64, margin: f64) -> Option<WallGeom> {
        match &self.shape {
            WallShape::Plane { point, normal } => plane_geometry(point, normal, x, r, margin),
            WallShape::Cylinder {
                base,
                axis,
                radius,
                height,
            } => {
                let q = x - base;
                let h = q.dot(axis);
                if h < -(r + margin) || h > height + r + margin {
                    return None;
                }
                let rho = q - axis * h;
                let rd = rho.norm();
                if rd <= 0.0 {
                    return None;
                }
                let radial = rho / rd;
                if (0.0..=*height).contains(&h) {
                    let overlap = r - (radius - rd);
                    return (overlap > -margin).then_some(WallGeom {
                        normal: radial,
                        overlap,
                    });
                }
                if rd >= *radius {
                    // Beyond an end and outside the shell: a rim face (annulus) or nothing.
                    return None;
                }
                // Beyond an end, inside: the nearest point of the shell is on its end circle.
                // This edge contact equals the surface contact at the end plane (h = 0 or
                // height) and the contact of a rim annulus of inner radius `radius` at the
                // circle (rd = radius), so the force is continuous across both.
                let to_edge = axis * (h.clamp(0.0, *height) - h) + radial * (radius - rd);
                let d = to_edge.norm();
                let overlap = r - d;
                (overlap > -margin && d > 0.0).then(|| WallGeom {
                    normal: to_edge / d,
                    overlap,
                })
            }
            WallShape::Annulus {
                centre,
                normal,
                inner,
                outer,
            } => {
                let q = x - centre;
                let dist = q.dot(normal);
                if dist < 0.0 || r - dist <= -margin {
                    return None;
                }
                let rd = (q - normal * dist).norm();
                if rd < inner - margin || rd > outer + margin {
                    return None;
                }
                let overlap = if rd < *inner || rd > *outer {
                    // Only a candidate for the Verlet list.
                    -margin
                } else {
                    r - dist
                };
                Some(WallGeom {
                    normal: -normal,
                    overlap,
                })
            }
        }
    }

    /// Moves the wall by one step with its current velocity.
    pub fn advance(&mut self, dt: f64) {
        let d = self.vel * dt;
        self.displacement += d;
        match &mut self.shape {
            WallShape::Plane { point, .. } => *point += d,
            WallShape::Cylinder { base, .. } => *base += d,
            WallShape::Annulus { centre, .. } => *centre += d,
        }
    }

    /// Sets the velocity for the coming step from the motion law and the force just measured.
    pub fn update_velocity(&mut self) {
        self.vel = match &self.motion {
            WallMotion::Fixed => Vec3::zeros(),
            WallMotion::Velocity(v) => *v,
            WallMotion::Servo {
                direction,
                target,
                gain,
                max_speed,
            } => {
                let measured = -self.force.dot(direction);
                let s = (gain * (target - measured)).clamp(-max_speed, *max_speed);
                direction * s
            }
        };
    }
}

/// Two unit vectors that with the unit `n` form a right-handed orthonormal basis `(t1, t2, n)`
/// (exact axes for an axis-aligned normal; the walls' drawing and their facet mapping use it).
pub fn tangent_basis(n: &Vec3) -> (Vec3, Vec3) {
    let helper = if n.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let t1 = n.cross(&helper).normalize();
    let t2 = n.cross(&t1);
    (t1, t2)
}

/// [`Wall::geometry`] of a plane through `point` with unit `normal` (into the domain).
#[inline(always)]
fn plane_geometry(point: &Vec3, normal: &Vec3, x: &Vec3, r: f64, margin: f64) -> Option<WallGeom> {
    let dist = (x - point).dot(normal);
    let overlap = r - dist;
    (overlap > -margin).then(|| WallGeom {
        normal: -normal,
        overlap,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring() -> Wall {
        Wall::new(
            "ring",
            WallShape::Cylinder {
                base: Vec3::zeros(),
                axis: Vec3::z(),
                radius: 1.0,
                height: 2.0,
            },
            WallMotion::Fixed,
            0,
        )
    }

    #[test]
    fn a_sphere_beyond_the_end_touches_the_end_circle() {
        // Centre 0.1 inside the radius and 0.2 above the top: the nearest point of the shell is
        // (1, 0, 2) at distance √(0.1² + 0.2²), so a sphere of r = 0.3 overlaps by 0.3 − √0.05.
        let w = ring();
        let g = w.geometry(&Vec3::new(0.9, 0.0, 2.2), 0.3, 0.0).unwrap();
        let d = (0.1f64 * 0.1 + 0.2 * 0.2).sqrt();
        assert!((g.overlap - (0.3 - d)).abs() < 1e-15);
        let n = Vec3::new(0.1, 0.0, -0.2) / d;
        assert!((g.normal - n).norm() < 1e-15, "{:?}", g.normal);
        // Below the base the same, mirrored.
        let g = w.geometry(&Vec3::new(0.0, -0.9, -0.2), 0.3, 0.0).unwrap();
        assert!((g.overlap - (0.3 - d)).abs() < 1e-15);
        // Out of reach of the circle: nothing (and a Verlet candidate within the margin).
        assert!(w.geometry(&Vec3::new(0.9, 0.0, 2.4), 0.3, 0.0).is_none());
        assert!(w.geometry(&Vec3::new(0.9, 0.0, 2.4), 0.3, 0.2).is_some());
        // Outside the shell beyond its end: a rim face's business, not the cylinder's.
        assert!(w.geometry(&Vec3::new(1.05, 0.0, 2.1), 0.3, 0.0).is_none());
    }

    #[test]
    fn the_edge_contact_continues_the_surface_contact_at_the_end_plane() {
        let w = ring();
        let (r, x) = (0.3, 0.85);
        let at = |z: f64| w.geometry(&Vec3::new(x, 0.0, z), r, 0.0).unwrap();
        let (inside, beyond) = (at(2.0), at(2.0 + 1e-9));
        // Overlap and normal change by O(1e-9) across h = height (float order: 1e-12).
        assert!((inside.overlap - beyond.overlap).abs() < 1e-12);
        assert!((inside.normal - beyond.normal).norm() < 1e-8);
        assert!((inside.overlap - (r - (1.0 - x))).abs() < 1e-15);
    }

    /// `may_touch` is conservative: a sphere it leaves out touches no wall after any move of
    /// sphere and wall (a translation) shorter than the margin. Checked on random positions
    /// around a plane, a ring (inside, beyond its ends, outside the shell) and a rim annulus
    /// (both sides), each moved by 20 random displacements of length up to the margin; and it
    /// keeps every pair that touches now.
    #[test]
    fn may_touch_leaves_out_only_pairs_a_short_move_cannot_bring_into_contact() {
        use rand::{Rng, SeedableRng};
        let walls = [
            Wall::new(
                "plane",
                WallShape::Plane {
                    point: Vec3::zeros(),
                    normal: Vec3::z(),
                },
                WallMotion::Fixed,
                0,
            ),
            ring(),
            Wall::new(
                "rim",
                WallShape::Annulus {
                    centre: Vec3::new(0.0, 0.0, 1.0),
                    normal: Vec3::z(),
                    inner: 1.0,
                    outer: 1.5,
                },
                WallMotion::Fixed,
                0,
            ),
        ];
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let (r, margin) = (0.3, 0.1);
        let (mut left_out, mut kept) = (0, 0);
        for w in &walls {
            for _ in 0..20_000 {
                let x = Vec3::new(
                    rng.gen_range(-2.0..2.0),
                    rng.gen_range(-2.0..2.0),
                    rng.gen_range(-1.0..3.0),
                );
                let touching = w.geometry(&x, r, 0.0).is_some_and(|g| g.overlap > 0.0);
                if w.may_touch(&x, r, margin) {
                    kept += 1;
                    continue;
                }
                assert!(!touching, "{}: a touching sphere at {x:?} left out", w.name);
                left_out += 1;
                for _ in 0..20 {
                    let d = Vec3::new(
                        rng.gen_range(-1.0..1.0),
                        rng.gen_range(-1.0..1.0),
                        rng.gen_range(-1.0..1.0),
                    );
                    if d.norm() == 0.0 {
                        continue;
                    }
                    let y = x + d / d.norm() * (margin * rng.gen_range(0.0..1.0));
                    assert!(
                        w.geometry(&y, r, 0.0).is_none_or(|g| g.overlap <= 0.0),
                        "{}: left out at {x:?}, touching at {y:?}",
                        w.name
                    );
                }
            }
        }
        // Both outcomes are exercised.
        assert!(
            left_out > 10_000 && kept > 5_000,
            "{left_out} left out, {kept} kept"
        );
    }
}

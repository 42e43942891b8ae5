//! Bodies and spheres as structure-of-arrays (hot data split by access pattern).
//!
//! Every sphere belongs to exactly one body. A free sphere is a body with one member whose offset
//! is zero; a clump is a body with several members stored contiguously. Forces are accumulated per
//! sphere (contacts act on spheres) and reduced per body in member order, so the sum order is fixed.

use super::{Quat, Vec3};

/// Translational and rotational degrees of freedom that a body may have blocked
/// (its acceleration along them is zero, so a prescribed velocity is kept).
pub mod dof {
    pub const X: u8 = 1;
    pub const Y: u8 = 2;
    pub const Z: u8 = 4;
    pub const RX: u8 = 8;
    pub const RY: u8 = 16;
    pub const RZ: u8 = 32;
    pub const ALL: u8 = 63;
}

/// Rigid bodies (free spheres and clumps).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Bodies {
    /// Centre of mass.
    pub pos: Vec<Vec3>,
    /// Initial centre of mass, for displacement output.
    pub pos0: Vec<Vec3>,
    /// Velocity at the half step (leapfrog).
    pub vel: Vec<Vec3>,
    /// Angular velocity (global frame) at the half step.
    pub omega: Vec<Vec3>,
    /// Angular momentum (global frame) at the half step; used by the aspherical integrator.
    pub ang_mom: Vec<Vec3>,
    /// Orientation: body (principal) frame to global frame.
    pub ori: Vec<Quat>,
    pub mass: Vec<f64>,
    /// Principal moments of inertia (body frame).
    pub inertia: Vec<Vec3>,
    /// True when the principal moments differ (clumps): rotation integrated from Euler's equations.
    pub aspherical: Vec<bool>,
    /// Blocked degrees of freedom, see [`dof`].
    pub blocked: Vec<u8>,
    /// First member sphere and number of members.
    pub members: Vec<(u32, u32)>,
    /// Total force and moment about the centre of mass, assembled each step.
    pub force: Vec<Vec3>,
    pub torque: Vec<Vec3>,
}

impl Bodies {
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
    pub fn is_clump(&self, b: usize) -> bool {
        self.members[b].1 > 1
    }
}

/// Spheres: the contact geometry. Positions and velocities are derived from their body.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Spheres {
    pub pos: Vec<Vec3>,
    /// Velocity of the sphere centre (body velocity plus ω × offset).
    pub vel: Vec<Vec3>,
    pub radius: Vec<f64>,
    pub body: Vec<u32>,
    /// Offset of the centre from the body's centre of mass, in the body frame.
    pub local: Vec<Vec3>,
    /// Index into the material table.
    pub material: Vec<u16>,
    /// Accumulated contact force and moment about the sphere centre.
    pub force: Vec<Vec3>,
    pub torque: Vec<Vec3>,
}

impl Spheres {
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

/// Bodies plus their spheres.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct State {
    pub bodies: Bodies,
    pub spheres: Spheres,
}

/// Description of one body to insert (spheres given in global coordinates).
#[derive(Debug, Clone)]
pub struct BodySpec {
    /// Member spheres: centre (global) and radius.
    pub spheres: Vec<(Vec3, f64)>,
    pub material: u16,
    pub velocity: Vec3,
    pub omega: Vec3,
    pub blocked: u8,
}

impl State {
    /// Adds a body whose mass properties were computed by the caller.
    ///
    /// `mass_props` gives mass, centre, principal moments and the principal frame.
    pub fn add_body(&mut self, spec: &BodySpec, props: &super::clump::MassProperties) -> usize {
        let b = self.bodies.len();
        let first = self.spheres.len() as u32;
        let rot = props.principal_frame;
        for &(c, r) in &spec.spheres {
            self.spheres.pos.push(c);
            self.spheres.radius.push(r);
            self.spheres.body.push(b as u32);
            self.spheres
                .local
                .push(rot.inverse_transform_vector(&(c - props.centre)));
            self.spheres.material.push(spec.material);
            self.spheres.vel.push(Vec3::zeros());
            self.spheres.force.push(Vec3::zeros());
            self.spheres.torque.push(Vec3::zeros());
        }
        let single = spec.spheres.len() == 1;
        let bd = &mut self.bodies;
        bd.pos.push(props.centre);
        bd.pos0.push(props.centre);
        bd.vel.push(spec.velocity);
        bd.omega.push(spec.omega);
        // L = R I Rᵀ ω
        let i_body = nalgebra::Matrix3::from_diagonal(&props.principal_moments);
        let r = rot.to_rotation_matrix();
        bd.ang_mom
            .push(r.matrix() * i_body * r.matrix().transpose() * spec.omega);
        bd.ori.push(if single { Quat::identity() } else { rot });
        bd.mass.push(props.mass);
        bd.inertia.push(props.principal_moments);
        let pm = props.principal_moments;
        let spread = (pm.max() - pm.min()) / pm.max().max(f64::MIN_POSITIVE);
        bd.aspherical.push(!single && spread > 1e-12);
        bd.blocked.push(spec.blocked);
        bd.members.push((first, spec.spheres.len() as u32));
        bd.force.push(Vec3::zeros());
        bd.torque.push(Vec3::zeros());
        self.update_members_of(b);
        b
    }

    /// Places the member spheres of body `b` from its pose and sets their velocities.
    #[inline]
    pub fn update_members_of(&mut self, b: usize) {
        let (first, n) = self.bodies.members[b];
        let x = self.bodies.pos[b];
        let v = self.bodies.vel[b];
        let w = self.bodies.omega[b];
        if n == 1 {
            let s = first as usize;
            self.spheres.pos[s] = x + self.bodies.ori[b].transform_vector(&self.spheres.local[s]);
            self.spheres.vel[s] = v;
            return;
        }
        let q = self.bodies.ori[b];
        for s in first as usize..(first + n) as usize {
            (self.spheres.pos[s], self.spheres.vel[s]) =
                super::place::member(&q, &x, &v, &w, &self.spheres.local[s]);
        }
    }

    pub fn update_all_members(&mut self) {
        for b in 0..self.bodies.len() {
            self.update_members_of(b);
        }
    }
}

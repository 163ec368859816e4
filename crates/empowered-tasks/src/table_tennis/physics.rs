//! Ball physics: flight with quadratic drag, table / net / floor contacts and the racket's
//! restitution law, with continuous contact detection inside every time step.
//!
//! Written by hand rather than with rapier: rapier offers only linear damping, while the
//! ball needs quadratic drag `a = −k_d·|v|·v − g·e_z`, and it has no way to express the
//! racket's restitution law `v_out = v_in + (1 + ε)·[n·(v_r − v_in)]·n` or the anisotropic
//! table bounce of the SL simulator.
//!
//! The flight is integrated with one classical RK4 step per time step (500 Hz by default;
//! the local error is far below a micrometre). Contacts are found on the cubic Hermite
//! interpolant of the step (positions and velocities at both ends): the earliest sign
//! change of a contact function is located by bisection, the flight is re-integrated up to
//! that instant, the contact is resolved, and the rest of the step continues from there.
//! A ball that moves several centimetres per step therefore cannot tunnel through the thin
//! racket, the net or the table.
//!
//! Geometry and simplifications (all distances in metres, the world frame of the module
//! docs): every contact is tested against the ball's centre offset by its radius, the
//! table is only its top surface (no edges), the net is a thin sheet at `y = 0` that the
//! ball touches when its centre is within one radius of it and not above the net's top,
//! and the racket is a two-sided thin disc whose rim is not modelled.
//!
//! ```
//! use empowered_tasks::table_tennis::physics::{Ball, ContactKind, Physics, PhysicsConfig};
//! use nalgebra::Vector3;
//!
//! let physics = Physics::new(PhysicsConfig::default()).unwrap();
//! // Drop a ball from 30 cm above the table: it bounces back to about 22 cm
//! // (0.88²·30 cm = 23.2 cm without drag).
//! let r = physics.config().ball_radius;
//! let mut ball = Ball::new(Vector3::new(0.0, -0.5, 0.30 + r), Vector3::zeros());
//! let mut contacts = Vec::new();
//! let mut apex: f64 = 0.0;
//! for _ in 0..1000 {
//!     physics.step(&mut ball, None, &mut contacts);
//!     if !contacts.is_empty() {
//!         apex = apex.max(ball.position.z - r);
//!     }
//! }
//! assert_eq!(contacts[0].kind, ContactKind::Table);
//! assert!((apex - 0.22).abs() < 0.01);
//! ```

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::task::TaskError;

/// All numbers of the ball model. The defaults are the spec's (SL simulator, ITTF).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Simulation time step in seconds (500 Hz).
    pub dt: f64,
    /// Gravitational acceleration in m/s².
    pub gravity: f64,
    /// Quadratic drag coefficient k_d in 1/m (ρ·C_D·A/(2m)).
    pub drag: f64,
    /// Magnus coefficient k_m: adds `k_m·(ω × v)` to the acceleration. Zero (off) by default.
    pub magnus: f64,
    /// Ball spin ω in rad/s, used only when `magnus` is non-zero.
    pub spin: [f64; 3],
    /// Ball radius in metres.
    pub ball_radius: f64,
    /// Table length along y.
    pub table_length: f64,
    /// Table width along x.
    pub table_width: f64,
    /// Table bounce factors `[x, y, z]`: v_x ← f_x·v_x, v_y ← f_y·v_y, v_z ← −f_z·v_z.
    pub table_bounce: [f64; 3],
    /// Net height above the table surface.
    pub net_height: f64,
    /// How far the net reaches beyond each side of the table.
    pub net_overhang: f64,
    /// Restitution of the ball off the net (v_y ← −e·v_y).
    pub net_restitution: f64,
    /// Height of the floor; the ball stops there.
    pub floor_z: f64,
    /// Radius of the racket disc.
    pub racket_radius: f64,
    /// Restitution ε of the racket law.
    pub racket_restitution: f64,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            dt: 1.0 / 500.0,
            gravity: 9.802,
            drag: 0.1414,
            magnus: 0.0,
            spin: [0.0; 3],
            ball_radius: 0.02,
            table_length: 2.74,
            table_width: 1.525,
            table_bounce: [0.68, 0.72, 0.88],
            net_height: 0.1525,
            net_overhang: 0.1525,
            net_restitution: 0.05,
            floor_z: -0.76,
            racket_radius: 0.076,
            racket_restitution: 0.78,
        }
    }
}

impl PhysicsConfig {
    /// Checks that every number is finite and in its physical range.
    pub fn validate(&self) -> Result<(), TaskError> {
        let bad = |what: &str, v: f64| {
            Err(TaskError::InvalidConfig(format!(
                "physics.{what} = {v}: it must be a finite number in its documented range"
            )))
        };
        let positive = [
            ("dt", self.dt),
            ("gravity", self.gravity),
            ("ball_radius", self.ball_radius),
            ("table_length", self.table_length),
            ("table_width", self.table_width),
            ("net_height", self.net_height),
            ("racket_radius", self.racket_radius),
        ];
        for (what, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(what, v);
            }
        }
        let non_negative = [
            ("drag", self.drag),
            ("net_overhang", self.net_overhang),
            ("net_restitution", self.net_restitution),
            ("racket_restitution", self.racket_restitution),
        ];
        for (what, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return bad(what, v);
            }
        }
        if self.dt > 0.05 {
            return bad("dt (at most 0.05 s)", self.dt);
        }
        if !self.magnus.is_finite() {
            return bad("magnus", self.magnus);
        }
        for (i, v) in self.spin.iter().chain(&self.table_bounce).enumerate() {
            if !v.is_finite() || (i >= 3 && *v < 0.0) {
                return bad("spin / table_bounce", *v);
            }
        }
        if !(self.floor_z.is_finite() && self.floor_z < 0.0) {
            return bad("floor_z (below the table surface)", self.floor_z);
        }
        Ok(())
    }
}

/// The ball: position and velocity of its centre, and whether it has come to rest on the floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ball {
    /// Centre position in the world frame.
    pub position: Vector3<f64>,
    /// Velocity in m/s.
    pub velocity: Vector3<f64>,
    /// True once the ball has reached the floor; it no longer moves.
    pub stopped: bool,
}

impl Ball {
    /// A flying ball.
    pub fn new(position: Vector3<f64>, velocity: Vector3<f64>) -> Self {
        Self {
            position,
            velocity,
            stopped: false,
        }
    }

    /// Mechanical energy per unit mass, `|v|²/2 + g·z`, which drag can only lower.
    pub fn specific_energy(&self, gravity: f64) -> f64 {
        0.5 * self.velocity.norm_squared() + gravity * self.position.z
    }
}

/// The racket's state at one instant: the disc's centre and unit normal, and the rigid-body
/// velocity of the disc (linear velocity of the centre and angular velocity).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RacketState {
    /// Centre of the disc.
    pub centre: Vector3<f64>,
    /// Unit normal of the disc (the racket is two-sided, so the sign does not matter).
    pub normal: Vector3<f64>,
    /// Velocity of the centre.
    pub velocity: Vector3<f64>,
    /// Angular velocity of the racket.
    pub angular_velocity: Vector3<f64>,
}

impl RacketState {
    /// Velocity of the racket at a point on the disc.
    pub fn point_velocity(&self, point: &Vector3<f64>) -> Vector3<f64> {
        self.velocity + self.angular_velocity.cross(&(point - self.centre))
    }

    /// Linear interpolation between two states (normal renormalised), `s ∈ [0, 1]`.
    pub fn lerp(&self, other: &RacketState, s: f64) -> RacketState {
        let n = self.normal.lerp(&other.normal, s);
        let norm = n.norm();
        RacketState {
            centre: self.centre.lerp(&other.centre, s),
            normal: if norm > 1e-12 { n / norm } else { self.normal },
            velocity: self.velocity.lerp(&other.velocity, s),
            angular_velocity: self.angular_velocity.lerp(&other.angular_velocity, s),
        }
    }
}

/// What the ball touched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ContactKind {
    /// The top surface of the table.
    Table,
    /// The net.
    Net,
    /// The floor (the ball stops).
    Floor,
    /// The racket.
    Racket,
}

/// One resolved contact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// What was touched.
    pub kind: ContactKind,
    /// Fraction of the step (of length `dt`) at which the contact happened, in `[0, 1]`.
    pub step_fraction: f64,
    /// Ball centre at the contact.
    pub position: Vector3<f64>,
    /// Ball velocity just before the contact.
    pub velocity_in: Vector3<f64>,
    /// Ball velocity just after the contact.
    pub velocity_out: Vector3<f64>,
}

/// The racket's motion over one step: its states at the start and at the end of the step.
/// In between, the pose is interpolated linearly (kinematic tracking at 500 Hz).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RacketMotion {
    /// State at the start of the step.
    pub start: RacketState,
    /// State at the end of the step.
    pub end: RacketState,
}

/// The ball simulator: a validated [`PhysicsConfig`].
#[derive(Debug, Clone, PartialEq)]
pub struct Physics {
    config: PhysicsConfig,
    spin: Vector3<f64>,
}

/// Bisection iterations for a contact time: 2⁻⁴⁰ of a step is far below a nanosecond.
const BISECTIONS: usize = 40;
/// At most this many contacts are resolved in one step (a guard against pathological
/// geometry such as a ball wedged between racket and table).
const MAX_CONTACTS_PER_STEP: usize = 4;

impl Physics {
    /// Validates the configuration.
    pub fn new(config: PhysicsConfig) -> Result<Self, TaskError> {
        config.validate()?;
        let spin = Vector3::from(config.spin);
        Ok(Self { config, spin })
    }

    /// The configuration.
    pub fn config(&self) -> &PhysicsConfig {
        &self.config
    }

    /// Flight acceleration: quadratic drag, gravity and (if enabled) the Magnus force.
    #[inline]
    pub fn acceleration(&self, velocity: &Vector3<f64>) -> Vector3<f64> {
        let c = &self.config;
        let mut a = velocity * (-c.drag * velocity.norm());
        a.z -= c.gravity;
        if c.magnus != 0.0 {
            a += self.spin.cross(velocity) * c.magnus;
        }
        a
    }

    /// Free flight over `h` seconds with one RK4 step (no contacts).
    #[inline]
    pub fn flight(
        &self,
        p: &Vector3<f64>,
        v: &Vector3<f64>,
        h: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let k1v = self.acceleration(v);
        let v2 = v + k1v * (0.5 * h);
        let k2v = self.acceleration(&v2);
        let v3 = v + k2v * (0.5 * h);
        let k3v = self.acceleration(&v3);
        let v4 = v + k3v * h;
        let k4v = self.acceleration(&v4);
        // The position derivatives are the stage velocities v, v2, v3, v4.
        let p_new = p + (v + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0);
        let v_new = v + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0);
        (p_new, v_new)
    }

    /// Advances the ball by one time step `dt`, resolving every contact inside the step.
    ///
    /// `racket` is the racket's motion over this step, or `None` when the racket takes no
    /// part. The racket hits at most once per call; the rule of at most one hit per
    /// stroke is kept by the caller passing `None` after a hit, as
    /// [`super::episode::simulate`] does. Resolved contacts are appended to `contacts` in
    /// time order.
    pub fn step(
        &self,
        ball: &mut Ball,
        racket: Option<&RacketMotion>,
        contacts: &mut Vec<Contact>,
    ) {
        if ball.stopped {
            return;
        }
        let dt = self.config.dt;
        let mut done = 0.0; // elapsed part of the step, in seconds
        let mut racket_active = racket.is_some();
        for _ in 0..MAX_CONTACTS_PER_STEP {
            let h = dt - done;
            if h <= 0.0 {
                return;
            }
            let (p1, v1) = self.flight(&ball.position, &ball.velocity, h);
            let seg = Segment {
                p0: ball.position,
                v0: ball.velocity,
                p1,
                v1,
                h,
            };
            let racket_now = racket.filter(|_| racket_active).map(|m| {
                let s0 = done / dt;
                (m.start.lerp(&m.end, s0), m.end)
            });
            match self.earliest_contact(&seg, racket_now.as_ref()) {
                None => {
                    ball.position = p1;
                    ball.velocity = v1;
                    return;
                }
                Some((kind, s)) => {
                    let (pc, vc) = self.flight(&ball.position, &ball.velocity, s * h);
                    let v_out = match kind {
                        ContactKind::Table => {
                            let [fx, fy, fz] = self.config.table_bounce;
                            Vector3::new(fx * vc.x, fy * vc.y, -fz * vc.z)
                        }
                        ContactKind::Net => {
                            Vector3::new(vc.x, -self.config.net_restitution * vc.y, vc.z)
                        }
                        ContactKind::Floor => Vector3::zeros(),
                        ContactKind::Racket => {
                            let (r0, r1) = racket_now.expect("racket contact needs a racket");
                            let r = r0.lerp(&r1, s);
                            racket_active = false;
                            self.racket_response(&pc, &vc, &r)
                        }
                    };
                    let step_fraction = (done + s * h) / dt;
                    contacts.push(Contact {
                        kind,
                        step_fraction,
                        position: pc,
                        velocity_in: vc,
                        velocity_out: v_out,
                    });
                    ball.position = pc;
                    ball.velocity = v_out;
                    done += s * h;
                    if kind == ContactKind::Floor {
                        ball.stopped = true;
                        return;
                    }
                }
            }
        }
        // Too many contacts in one step: finish the step in free flight rather than loop.
        let h = dt - done;
        if h > 0.0 {
            let (p1, v1) = self.flight(&ball.position, &ball.velocity, h);
            ball.position = p1;
            ball.velocity = v1;
        }
    }

    /// The racket law: `v_out = v_in + (1 + ε)·[n·(v_r − v_in)]·n` at the contact point.
    pub fn racket_response(
        &self,
        position: &Vector3<f64>,
        v_in: &Vector3<f64>,
        racket: &RacketState,
    ) -> Vector3<f64> {
        let n = racket.normal;
        // The contact point is the foot of the ball centre on the disc plane.
        let point = position - n * (position - racket.centre).dot(&n);
        let v_r = racket.point_velocity(&point);
        v_in + n * ((1.0 + self.config.racket_restitution) * n.dot(&(v_r - v_in)))
    }

    /// The earliest contact within the segment, as (kind, fraction of the segment).
    fn earliest_contact(
        &self,
        seg: &Segment,
        racket: Option<&(RacketState, RacketState)>,
    ) -> Option<(ContactKind, f64)> {
        let c = &self.config;
        let r = c.ball_radius;
        let mut best: Option<(ContactKind, f64)> = None;
        let mut consider = |kind: ContactKind, s: Option<f64>| {
            if let Some(s) = s {
                if best.is_none_or(|(_, b)| s < b) {
                    best = Some((kind, s));
                }
            }
        };
        // Table: the ball's bottom reaches z = 0 moving down, with its centre over the table.
        let table = seg.plane_crossing(2, 1.0, r).filter(|&s| {
            let (p, v) = seg.at(s);
            v.z < 0.0 && p.x.abs() <= 0.5 * c.table_width && p.y.abs() <= 0.5 * c.table_length
        });
        consider(ContactKind::Table, table);
        // Floor.
        consider(
            ContactKind::Floor,
            seg.plane_crossing(2, 1.0, r + c.floor_z),
        );
        // Net: the ball's surface reaches the sheet y = 0 from either side.
        let side = seg.p0.y.signum();
        if side != 0.0 {
            let net = seg.plane_crossing(1, side, r).filter(|&s| {
                let (p, v) = seg.at(s);
                v.y * side < 0.0
                    && p.x.abs() <= 0.5 * c.table_width + c.net_overhang
                    && p.z >= 0.0
                    && p.z <= c.net_height
            });
            consider(ContactKind::Net, net);
        }
        if let Some((r0, r1)) = racket {
            consider(ContactKind::Racket, self.racket_crossing(seg, r0, r1));
        }
        best
    }

    /// First time the ball's surface reaches the moving racket disc from the side it
    /// started on, while approaching it.
    fn racket_crossing(&self, seg: &Segment, r0: &RacketState, r1: &RacketState) -> Option<f64> {
        let radius = self.config.ball_radius;
        let d0 = (seg.p0 - r0.centre).dot(&r0.normal);
        // Quick reject: the ball stays far from the racket during this short step.
        let reach = self.config.racket_radius + radius;
        let dist0 = (seg.p0 - r0.centre).norm();
        let dist1 = (seg.p1 - r1.centre).norm();
        let travel = (seg.p1 - seg.p0).norm() + (r1.centre - r0.centre).norm();
        if dist0.min(dist1) > reach + travel {
            return None;
        }
        // A ball already touching or penetrating the disc at the step start is left alone:
        // it was either just hit or has been beside the disc edge-on.
        if d0.abs() <= radius {
            return None;
        }
        let side = d0.signum();
        let s = seg.crossing_with(|s, p| {
            let r = r0.lerp(r1, s);
            side * (p - r.centre).dot(&r.normal) - radius
        })?;
        let (p, v) = seg.at(s);
        let r = r0.lerp(r1, s);
        let offset = p - r.centre;
        let normal_offset = offset.dot(&r.normal);
        let radial = (offset - r.normal * normal_offset).norm();
        let approaching = side * r.normal.dot(&(v - r.point_velocity(&p))) < 0.0;
        (radial <= self.config.racket_radius && approaching).then_some(s)
    }
}

/// One step of flight, interpolated by a cubic Hermite curve (4th-order accurate).
struct Segment {
    p0: Vector3<f64>,
    v0: Vector3<f64>,
    p1: Vector3<f64>,
    v1: Vector3<f64>,
    h: f64,
}

impl Segment {
    /// Position and velocity on the Hermite interpolant at fraction `s`.
    fn at(&self, s: f64) -> (Vector3<f64>, Vector3<f64>) {
        let (s2, s3) = (s * s, s * s * s);
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = s3 - 2.0 * s2 + s;
        let h01 = -2.0 * s3 + 3.0 * s2;
        let h11 = s3 - s2;
        let p = self.p0 * h00 + self.v0 * (h10 * self.h) + self.p1 * h01 + self.v1 * (h11 * self.h);
        let d00 = 6.0 * s2 - 6.0 * s;
        let d10 = 3.0 * s2 - 4.0 * s + 1.0;
        let d01 = -d00;
        let d11 = 3.0 * s2 - 2.0 * s;
        let v = (self.p0 * d00 + self.p1 * d01) / self.h + self.v0 * d10 + self.v1 * d11;
        (p, v)
    }

    /// First `s ∈ (0, 1]` at which the ball centre reaches the plane
    /// `side·p[axis] = offset` from the positive side.
    #[inline(always)]
    fn plane_crossing(&self, axis: usize, side: f64, offset: f64) -> Option<f64> {
        let f0 = side * self.p0[axis] - offset;
        let f1 = side * self.p1[axis] - offset;
        if f0 <= 0.0 {
            return None;
        }
        if f1 > 0.0 {
            // First without a division: |v − Δ| ≤ |v| + |Δ| bounds the bow below from
            // above (with a rounding allowance), so this skips only where the test below
            // would.
            let d = (self.p1[axis] - self.p0[axis]).abs();
            let loose = 0.25 * (self.h * (self.v0[axis].abs() + self.v1[axis].abs()) + 2.0 * d);
            if f0.min(f1) > loose * (1.0 + 1e-12) {
                return None;
            }
        }
        self.near_plane_crossing(axis, side, offset, f0, f1)
    }

    /// [`Segment::plane_crossing`] once the quick test has not decided.
    #[inline(never)]
    fn near_plane_crossing(
        &self,
        axis: usize,
        side: f64,
        offset: f64,
        f0: f64,
        f1: f64,
    ) -> Option<f64> {
        if f1 > 0.0 {
            // The Hermite curve departs from the chord by at most h/4·(|v0 − Δ| + |v1 − Δ|)
            // along the axis (Δ the chord's velocity): far from the plane at both ends, it
            // cannot have touched it in between. This skips the midpoint almost always.
            let chord = (self.p1[axis] - self.p0[axis]) / self.h;
            let bow =
                0.25 * self.h * ((self.v0[axis] - chord).abs() + (self.v1[axis] - chord).abs());
            if f0.min(f1) > bow {
                return None;
            }
        }
        self.crossing_with(|_, p| side * p[axis] - offset)
    }

    /// As [`Segment::crossing`], for a function of the fraction and the position.
    ///
    /// The function is sampled at the ends and the midpoint: within a 2 ms step a contact
    /// function cannot dip below zero and back between three samples except in grazing
    /// contacts, whose effect is negligible.
    fn crossing_with(&self, f: impl Fn(f64, &Vector3<f64>) -> f64) -> Option<f64> {
        let f0 = f(0.0, &self.p0);
        if f0 <= 0.0 {
            return None;
        }
        let fm = f(0.5, &self.at(0.5).0);
        let (mut lo, mut hi) = if fm <= 0.0 {
            (0.0, 0.5)
        } else if f(1.0, &self.p1) <= 0.0 {
            (0.5, 1.0)
        } else {
            return None;
        };
        for _ in 0..BISECTIONS {
            let mid = 0.5 * (lo + hi);
            if f(mid, &self.at(mid).0) <= 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    }
}

/// The steps of one launch's flight without the racket, computed once so that episodes
/// from the same launch replay them instead of integrating again.
///
/// A step without the racket is a function of the ball's state alone, so wherever an
/// episode's ball at step k has the bits of this flight's ball at step k and the racket
/// takes no part in the step, the step's result is this flight's, bit for bit. With the
/// noise-free ball gun every rollout starts from the same launch and replays the incoming
/// flight up to the racket's reach, and a miss replays all of it.
///
/// ```
/// use empowered_tasks::table_tennis::physics::{FreeFlight, Physics, PhysicsConfig};
/// use empowered_tasks::table_tennis::player::BallGun;
///
/// let physics = Physics::new(PhysicsConfig::default()).unwrap();
/// let launch = BallGun::default().nominal();
/// let flight = FreeFlight::new(&physics, launch, 100);
/// let (mut ball, mut contacts) = (launch, Vec::new());
/// physics.step(&mut ball, None, &mut contacts);
/// let (next, cached) = flight.step(&physics, 0, &launch).unwrap();
/// assert_eq!((*next, cached), (ball, &contacts[..]));
/// // Another state at that step, or another physics, is not served.
/// assert!(flight.step(&physics, 1, &launch).is_none());
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct FreeFlight {
    config: PhysicsConfig,
    /// The ball before step k is `balls[k]`, after it `balls[k + 1]`.
    balls: Vec<Ball>,
    contacts: Vec<Contact>,
    /// Step k's contacts are `contacts[ends[k]..ends[k + 1]]`.
    ends: Vec<usize>,
}

impl FreeFlight {
    /// The first `steps` steps from `launch` (fewer if the ball stops on the floor, after
    /// which it no longer moves; a stopped ball's step is not served).
    pub fn new(physics: &Physics, launch: Ball, steps: usize) -> Self {
        let mut ball = launch;
        let (mut balls, mut contacts, mut ends) = (vec![ball], Vec::new(), vec![0]);
        for _ in 0..steps {
            if ball.stopped {
                break;
            }
            physics.step(&mut ball, None, &mut contacts);
            balls.push(ball);
            ends.push(contacts.len());
        }
        Self {
            config: physics.config().clone(),
            balls,
            contacts,
            ends,
        }
    }

    /// The number of steps held.
    pub fn len(&self) -> usize {
        self.balls.len() - 1
    }

    /// True if no step is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether `physics` is the one the steps were computed with.
    pub fn serves(&self, physics: &Physics) -> bool {
        physics.config == self.config
    }

    /// Step `k` without the racket from `ball` (the ball after it and the step's contacts),
    /// if `ball` has the bits of this flight's ball before step `k` and `physics` is the
    /// flight's; `None` otherwise. Equivalent to [`Physics::step`] with no racket.
    pub fn step(&self, physics: &Physics, k: usize, ball: &Ball) -> Option<(&Ball, &[Contact])> {
        if !self.serves(physics) {
            return None;
        }
        self.step_unchecked(k, ball)
    }

    /// [`Self::step`] for a physics already checked with [`Self::serves`].
    #[inline]
    pub(crate) fn step_unchecked(&self, k: usize, ball: &Ball) -> Option<(&Ball, &[Contact])> {
        let before = self.balls.get(k)?;
        let next = self.balls.get(k + 1)?;
        let bits = |b: &Ball| {
            let (p, v) = (&b.position, &b.velocity);
            [p.x, p.y, p.z, v.x, v.y, v.z].map(f64::to_bits)
        };
        (bits(before) == bits(ball) && !ball.stopped)
            .then(|| (next, &self.contacts[self.ends[k]..self.ends[k + 1]]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_matches_endpoints() {
        let physics = Physics::new(PhysicsConfig::default()).unwrap();
        let p0 = Vector3::new(0.1, 0.2, 0.3);
        let v0 = Vector3::new(1.0, -4.0, 3.0);
        let (p1, v1) = physics.flight(&p0, &v0, 0.002);
        let seg = Segment {
            p0,
            v0,
            p1,
            v1,
            h: 0.002,
        };
        let (pa, va) = seg.at(0.0);
        let (pb, vb) = seg.at(1.0);
        assert!((pa - p0).norm() < 1e-15 && (pb - p1).norm() < 1e-15);
        assert!((va - v0).norm() < 1e-12 && (vb - v1).norm() < 1e-12);
        // The midpoint agrees with a half step of flight to well below a micrometre.
        let (pm, _) = physics.flight(&p0, &v0, 0.001);
        assert!((seg.at(0.5).0 - pm).norm() < 1e-9);
    }

    #[test]
    fn invalid_config_is_rejected() {
        let config = PhysicsConfig {
            dt: 0.0,
            ..PhysicsConfig::default()
        };
        assert!(Physics::new(config).is_err());
        let config = PhysicsConfig {
            drag: f64::NAN,
            ..PhysicsConfig::default()
        };
        assert!(Physics::new(config).is_err());
    }
}

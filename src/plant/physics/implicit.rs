//! The default solver: one step of inertia, Coulomb friction and the drivetrains as one small convex
//! problem, solved exactly by Newton's method.
//!
//! Over a step of length h the plant's velocities x' (each body's vx, vy, ω_z, and each wheel's spin)
//! minimise
//!
//! ```text
//! f(x') = ½ (x' − x)ᵀ M (x' − x) − h·eᵀx' + h Σ_k ψ_k(u_k(x')) + h Σ_s φ_s(x'_s)
//! ```
//!
//! * M: masses, yaw inertias and spin inertias; e: external forces (none in the plant);
//! * u_k = G_k x': contact k's slip, the slider's velocity at the contact point minus the surface's,
//!   minus the rim speed r·ω·a of a wheel rolling along a, and for an O-ring patch with spin friction
//!   a third row e·(ω_slider − ω_surface), the patch's twist rate times its spin lever e;
//! * ψ_k: Coulomb friction with its circle, a Huber function of the slip: ½c|u|² while c|u| ≤ μN,
//!   μN|u| − (μN)²/2c beyond. Its gradient is the friction force: −c·u (stick, with a creep of F/c),
//!   or exactly μN against the slip at the end of the step (slide). |F| ≤ μN in every direction.
//!   An O-ring patch generalises it ([`ContactLaw`]): a radial function of the patch's deflection at
//!   the end of the step, with the brush model's curve, whose wrench stays inside the combined limit
//!   surface (|F|/μN)² + (|τ|/(μN·e))² ≤ 1; its deflection is carried from step to step;
//! * φ_s: one-dimensional Huber terms on a spin: the velocity servo (centred on the command, slope k,
//!   saturating at τ_max) and the threshold torque (centred on 0, saturating at τ_c).
//!
//! The minimiser's optimality condition M(x' − x)/h = e + Σ G_kᵀF_k + Σ torques is implicit Euler of the
//! momentum balance with Coulomb's law holding at the end of the step: stick inside the circle, slide
//! with μN opposite the slip — the maximal-dissipation principle, the same law the joint solver
//! (`friction`) approximates by re-solving. f is convex and C¹, M makes it strictly convex, so the
//! minimum is unique and Newton's method with a line search finds it; with ten unknowns a step costs a
//! few 10 × 10 Cholesky factorisations. This is the primal formulation of soft-contact solvers such as
//! MuJoCo's (Todorov 2014) restricted to tangential friction, which is all a top-down scene has.
//!
//! The stick stiffness c of a contact is `rigidity / λ_max(G M⁻¹ Gᵀ)`: a contact held by a force F
//! creeps at F/c, the same softening as a rapier velocity motor with that damping factor.
//!
//! Not here: which contacts exist or what loads them (`plant`), the drivetrain law in closed form
//! (`drivetrain`, which the tests compare against).

// Dense 10 × 10 linear algebra reads best with indices.
#![allow(clippy::needless_range_loop)]

use nalgebra::Vector2;

/// A damped step's line search stops where the slope along the direction has fallen to this fraction
/// of its start: the minimum along the line, to rounding. A looser stop (1 %, a curvature condition)
/// let Newton zigzag between two directions with steps of 1e-5 on hard problems (a proptest case).
pub(crate) const LINE_SEARCH_SLOPE: f64 = 1e-10;

/// A Newton step of at most this many units of the last place of every velocity ends the solve: it
/// is at the rounding floor of the gradient bound (converged only if that floor is within the
/// tolerance).
const STALL_ULPS: f64 = 4.0;

/// Most unknowns a problem can have: two bodies (3 each) and four wheel spins.
pub(crate) const MAX_DOFS: usize = 10;

/// A Huber function of one variable: ½k(x − c)² while k|x − c| ≤ L, then L|x − c| − L²/2k. Its slope
/// is k(x − c) saturated at ±L.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Huber {
    /// c: where the function has its minimum.
    pub(crate) center: f64,
    /// k: curvature of the quadratic part.
    pub(crate) stiffness: f64,
    /// L: the slope's saturation.
    pub(crate) limit: f64,
}

impl Huber {
    fn slope(&self, x: f64) -> f64 {
        (self.stiffness * (x - self.center)).clamp(-self.limit, self.limit)
    }

    fn curvature(&self, x: f64) -> f64 {
        // A zero limit is no term at all (not a stiff spring at its centre).
        if self.limit > 0.0 && self.stiffness * (x - self.center).abs() <= self.limit {
            self.stiffness
        } else {
            0.0
        }
    }
}

/// A body's velocity variables in a problem: vx, vy, ω_z at `first`, `first + 1`, `first + 2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BodyVars {
    /// Index of the body's vx in the problem's variables.
    pub(crate) first: usize,
    /// Centre of mass, world (m).
    pub(crate) centre: Vector2<f64>,
}

/// A wheel's spin variable in a problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SpinVar {
    /// Index of the wheel's spin variable in the problem.
    pub(crate) var: usize,
    /// Rolling direction, world (unit).
    pub(crate) axis: Vector2<f64>,
    /// Wheel radius (m).
    pub(crate) radius: f64,
}

/// The shape of a contact's force against its deflection z (see [`ContactLaw`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum ForceShape {
    /// min(K|z|, L): linear, then flat at the limit (a stiff stick, then Coulomb sliding).
    Huber,
    /// The brush model's curve with a parabolic pressure over the patch: with θ = K|z|/3L,
    /// L(3θ − 3θ² + θ³) up to θ = 1, then L (full sliding). Linear slope K at zero, smooth at θ = 1.
    Brush,
}

impl ForceShape {
    /// Deflection (m) where the force reaches the limit `l` (N) at initial stiffness `k` (N/m).
    fn zone(&self, k: f64, l: f64) -> f64 {
        match self {
            ForceShape::Huber => l / k,
            ForceShape::Brush => 3.0 * l / k,
        }
    }

    /// (Φ(s), f(s) = Φ'(s), f'(s)) at deflection s ≥ 0, for stiffness k and limit l.
    /// `zone` is [`Self::zone`] of `k` and `l` (kept by the contact).
    #[inline(always)]
    fn eval_in(&self, zone: f64, k: f64, l: f64, s: f64) -> (f64, f64, f64) {
        if l <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        match self {
            ForceShape::Huber if s <= zone => (0.5 * k * s * s, k * s, k),
            ForceShape::Huber => (l * s - 0.5 * l * zone, l, 0.0),
            ForceShape::Brush if s < zone => {
                let t = s / zone;
                let u = 1.0 - t;
                // Φ = L·zone·(3t²/2 − t³ + t⁴/4), f = L(1 − (1 − t)³), f' = 3L(1 − t)²/zone.
                (
                    l * zone * (1.5 * t * t - t * t * t + 0.25 * t * t * t * t),
                    l * (1.0 - u * u * u),
                    3.0 * l * u * u / zone,
                )
            }
            ForceShape::Brush => (l * zone * 0.75 + l * (s - zone), l, 0.0),
        }
    }
}

/// How a contact's friction depends on its motion over the step.
///
/// The contact carries a deflection z (m; a 2-vector, or a 3-vector whose third entry is e times the
/// patch's twist, e the spin lever): z' = ρ(z₀ + h·u') at the end of the step, where u' = G x' is the
/// slip at the end of the step and ρ = 1/(1 + h|V|/ℓ) lets a rolling patch renew its bristles over the
/// relaxation length ℓ (the patch's half-length, as in a tyre's brush model). The friction wrench is
/// F = −∇Φ(y), y the deflection z' plus the rubber's damper (`damping_time_s`; y = z' for a
/// lossless patch), a radial function of |y| with slope K at zero and limit L = μN, so
/// (|F|/μN)² + (|τ|/(μN·e))² ≤ 1 — the combined limit surface of sliding and spin.
///
/// A rigid contact (the old stick law) is the same with z₀ = 0, ρ = 1 and K = c/h for a stick
/// stiffness c (N per m/s): its force is c·u' up to μN.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ContactLaw {
    /// K: stiffness of the force against the deflection at zero (N/m).
    pub(crate) stiffness_n_per_m: f64,
    /// L = μN (N).
    pub(crate) limit_n: f64,
    /// How the force grows with deflection up to the limit.
    pub(crate) shape: ForceShape,
    /// z₀: deflection at the step's start (m; third entry e·twist).
    pub(crate) deflection: [f64; 3],
    /// ρ = 1/(1 + h|V|/ℓ) (dimensionless, 0 < ρ ≤ 1).
    pub(crate) renewal: f64,
    /// e: the spin lever (m): a twist rate ω of the patch is a slip e·ω. 0: no spin friction (two
    /// slip rows).
    pub(crate) spin_lever_m: f64,
    /// τ = c/K: the rubber's Kelvin–Voigt damping time (s), its damper c in parallel with the
    /// stiffness K. 0: a lossless patch. Without `shear_rate_damper`, the force is the shape's
    /// curve at y = z' + τ·ρu', the deflection at the step's end plus τ times the patch's slip, so
    /// it is K z' + c ż while the patch sticks without rolling, and still at most μN while it
    /// slides; backward Euler's own damper K·h comes on top of it.
    pub(crate) damping_time_s: f64,
    /// The damper at d = τ − h on the bristles' shear rate over the step
    /// ([`Self::step_damping_time`]): the force is the shape's curve at y = z' + d·(z' − z₀)/h
    /// (the bristles' relaxation as the patch rolls included), K z' + K d ż while it sticks.
    pub(crate) shear_rate_damper: bool,
}

impl ContactLaw {
    /// d = τ − h, the shear-rate damper a step of `h` seconds puts beside the spring taken at the
    /// step's end (s, as a damping time; 0 for a lossless patch or a step longer than τ).
    ///
    /// Backward Euler evaluates the spring at the end of the step, K·z' = K·z₀ + K·h·ż: the
    /// spring at the start plus a damper K·h, a numerical damping ratio ωh/2 beside the rubber's
    /// τω/2 at every frequency ω (18 % of it at 0.25 ms for the chassis's 43.5 Hz ringing). With
    /// the damper at K(τ − h) the two add up to the rubber's Kτ, so a sticking patch's ringing
    /// decays at the rubber's rate whatever the step (to O((ωh)²)). The damper acts on the
    /// bristles' shear rate ż = (z' − z₀)/h, which vanishes while a patch rolls steadily: its
    /// creep stiffness does not depend on the step either. A step longer than τ keeps backward
    /// Euler's K·h.
    pub(crate) fn step_damping_time(&self, h: f64) -> f64 {
        (self.damping_time_s - h).max(0.0)
    }

    /// ρ = 1/(1 + h|V|/ℓ): implicit Euler of a deflection that relaxes as the patch rolls at `speed`
    /// (m/s) over the relaxation length `length` (m), dz/dt = u − |V|·z/ℓ.
    pub(crate) fn renewal(h: f64, speed: f64, length: f64) -> f64 {
        1.0 / (1.0 + h * speed.abs() / length)
    }
}

/// Most variables one contact's rows reach: a slider's three, a surface body's three and a spin.
const CONTACT_VARS: usize = 7;

/// One friction contact: z = offset + G x as a sparse 3-row map, its law, and its weight 1/ρ.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Contact {
    idx: [usize; CONTACT_VARS],
    gx: [f64; CONTACT_VARS],
    gy: [f64; CONTACT_VARS],
    gz: [f64; CONTACT_VARS],
    n: usize,
    /// Whether `idx[..n]` ascends (set by `rows`): then the contact's part of the Hessian's lower
    /// triangle is its pairs b ≤ a.
    ascending: bool,
    /// `shape.zone(stiffness, limit)`, kept whenever the law is set (`set_zone`).
    zone: f64,
    offset: [f64; 3],
    weight: f64,
    limit: f64,
    stiffness: f64,
    shape: ForceShape,
    spin_lever: f64,
    /// ρ(h + τ), or ρ(h + d) with the shear-rate damper: the map from slip (m/s) to the
    /// deflection the force law sees (m).
    slip_to_z: f64,
    /// τ/(h + τ), or d/(h + d): the share of the start deflection in the carried deflection when
    /// the force law's argument is y: z' = (1 − share)·y + share·start (0 without damping).
    damped_share: f64,
    /// The start deflection in the carried one: ρz₀, or z₀ with the shear-rate damper (m; third
    /// entry e·twist).
    start: [f64; 3],
}

type V3 = nalgebra::Vector3<f64>;

/// One contact's force curve at a deflection z: z, |z|, f(|z|) and f'(|z|) (0 and 0 at |z| = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Evaluated {
    z: V3,
    s: f64,
    f: f64,
    df: f64,
}

impl Contact {
    /// A slot before `rows` writes it.
    const EMPTY: Contact = Contact {
        idx: [0; CONTACT_VARS],
        gx: [0.0; CONTACT_VARS],
        gy: [0.0; CONTACT_VARS],
        gz: [0.0; CONTACT_VARS],
        n: 0,
        ascending: true,
        zone: 0.0,
        offset: [0.0; 3],
        weight: 1.0,
        limit: 0.0,
        stiffness: 0.0,
        shape: ForceShape::Huber,
        spin_lever: 0.0,
        slip_to_z: 1.0,
        damped_share: 0.0,
        start: [0.0; 3],
    };

    /// Appends variable `var` (of a problem's `n`) with its three row entries.
    #[inline(always)]
    fn add(&mut self, n: usize, var: usize, gx: f64, gy: f64, gz: f64) {
        debug_assert!(var < n, "variable {var} of {n}");
        let j = self.n;
        if j > 0 && self.idx[j - 1] >= var {
            self.ascending = false;
        }
        self.idx[j] = var;
        self.gx[j] = gx;
        self.gy[j] = gy;
        self.gz[j] = gz;
        self.n = j + 1;
    }

    /// Scales the rows by `slip_to_z` (slip to deflection).
    fn scale_rows(&mut self) {
        for j in 0..self.n {
            self.gx[j] *= self.slip_to_z;
            self.gy[j] *= self.slip_to_z;
            self.gz[j] *= self.slip_to_z;
        }
    }

    /// The deflection at velocities x.
    #[inline(always)]
    fn z(&self, x: &[f64; MAX_DOFS]) -> V3 {
        let start = V3::new(self.offset[0], self.offset[1], self.offset[2]);
        match self.n {
            3 => self.accumulate::<3>(start, x),
            4 => self.accumulate::<4>(start, x),
            7 => self.accumulate::<7>(start, x),
            _ => self.accumulate_any(start, x),
        }
    }

    /// The change of z along a direction d (no offset).
    #[inline(always)]
    fn dz(&self, d: &[f64; MAX_DOFS]) -> V3 {
        match self.n {
            3 => self.accumulate::<3>(V3::zeros(), d),
            4 => self.accumulate::<4>(V3::zeros(), d),
            7 => self.accumulate::<7>(V3::zeros(), d),
            _ => self.accumulate_any(V3::zeros(), d),
        }
    }

    /// `start + G x` with the contact's N variables known at compile time: the operations of
    /// [`Self::accumulate_any`] in its order (the plant's contacts have 3, 4 or 7 variables: a
    /// body; a body and a spin; two bodies and a spin).
    #[inline(always)]
    fn accumulate<const N: usize>(&self, start: V3, x: &[f64; MAX_DOFS]) -> V3 {
        let mut z = start;
        for j in 0..N {
            let v = x[self.idx[j]];
            z.x += self.gx[j] * v;
            z.y += self.gy[j] * v;
            z.z += self.gz[j] * v;
        }
        z
    }

    /// `start + G x` over the contact's variables.
    fn accumulate_any(&self, start: V3, x: &[f64; MAX_DOFS]) -> V3 {
        let mut z = start;
        for j in 0..self.n {
            let v = x[self.idx[j]];
            z.x += self.gx[j] * v;
            z.y += self.gy[j] * v;
            z.z += self.gz[j] * v;
        }
        z
    }

    /// `g += Gᵀ d` (a contact's part of the gradient), N as in [`Self::accumulate`].
    #[inline(always)]
    fn scatter<const N: usize>(&self, d: V3, g: &mut [f64; MAX_DOFS]) {
        for j in 0..N {
            g[self.idx[j]] += self.gx[j] * d.x + self.gy[j] * d.y + self.gz[j] * d.z;
        }
    }

    /// `g += Gᵀ d`, at the compile-time size of the contact's 3, 4 or 7 variables when it has one.
    #[inline(always)]
    fn scatter_sized(&self, d: V3, g: &mut [f64; MAX_DOFS]) {
        match self.n {
            3 => self.scatter::<3>(d, g),
            4 => self.scatter::<4>(d, g),
            7 => self.scatter::<7>(d, g),
            _ => self.scatter_any(d, g),
        }
    }

    /// `g += Gᵀ d` over the contact's variables.
    fn scatter_any(&self, d: V3, g: &mut [f64; MAX_DOFS]) {
        for j in 0..self.n {
            g[self.idx[j]] += self.gx[j] * d.x + self.gy[j] * d.y + self.gz[j] * d.z;
        }
    }

    /// The lower triangle of `Gᵀ H G` added to `hm` (H the 3 × 3 symmetric
    /// `[xx, xy, xz, yy, yz, zz]`), N as in [`Self::accumulate`]; see [`Self::add_hessian_any`].
    #[inline(always)]
    fn add_hessian<const N: usize>(&self, hh: [f64; 6], hm: &mut [[f64; MAX_DOFS]; MAX_DOFS]) {
        let [hxx, hxy, hxz, hyy, hyz, hzz] = hh;
        let ascending = self.ascending;
        for a in 0..N {
            let ta = hxx * self.gx[a] + hxy * self.gy[a] + hxz * self.gz[a];
            let tb = hxy * self.gx[a] + hyy * self.gy[a] + hyz * self.gz[a];
            let tc = hxz * self.gx[a] + hyz * self.gy[a] + hzz * self.gz[a];
            let row = &mut hm[self.idx[a]];
            if ascending {
                // `0..a + 1`, not `0..=a`: the same pairs in the same order, without an inclusive
                // range's extra test on every pass.
                for b in 0..a + 1 {
                    row[self.idx[b]] += ta * self.gx[b] + tb * self.gy[b] + tc * self.gz[b];
                }
            } else {
                for b in 0..N {
                    if self.idx[b] <= self.idx[a] {
                        row[self.idx[b]] += ta * self.gx[b] + tb * self.gy[b] + tc * self.gz[b];
                    }
                }
            }
        }
    }

    /// [`Self::add_hessian`] at the compile-time size of the contact's 3, 4 or 7 variables when it
    /// has one, else [`Self::add_hessian_any`].
    #[inline(always)]
    fn add_hessian_sized(&self, hh: [f64; 6], hm: &mut [[f64; MAX_DOFS]; MAX_DOFS]) {
        match self.n {
            3 => self.add_hessian::<3>(hh, hm),
            4 => self.add_hessian::<4>(hh, hm),
            7 => self.add_hessian::<7>(hh, hm),
            _ => self.add_hessian_any(hh, hm),
        }
    }

    /// The lower triangle of `Gᵀ H G` added to `hm` over the contact's variables. A contact's
    /// variables ascend (`rows`: one body's three, the other's, the spin), so its part of the
    /// lower triangle is b ≤ a; otherwise each pair is tested.
    fn add_hessian_any(&self, hh: [f64; 6], hm: &mut [[f64; MAX_DOFS]; MAX_DOFS]) {
        let [hxx, hxy, hxz, hyy, hyz, hzz] = hh;
        let ascending = self.ascending;
        for a in 0..self.n {
            // (H G)_a
            let ta = hxx * self.gx[a] + hxy * self.gy[a] + hxz * self.gz[a];
            let tb = hxy * self.gx[a] + hyy * self.gy[a] + hyz * self.gz[a];
            let tc = hxz * self.gx[a] + hyz * self.gy[a] + hzz * self.gz[a];
            let row = &mut hm[self.idx[a]];
            let upto = if ascending { a + 1 } else { self.n };
            for b in 0..upto {
                if ascending || self.idx[b] <= self.idx[a] {
                    row[self.idx[b]] += ta * self.gx[b] + tb * self.gy[b] + tc * self.gz[b];
                }
            }
        }
    }

    fn zone(&self) -> f64 {
        self.zone
    }

    /// Keeps the zone of the law as it is now set.
    fn set_zone(&mut self) {
        self.zone = self.shape.zone(self.stiffness, self.limit);
    }

    /// The force curve at deflection z: what [`Self::gradient_of`] and [`Self::hessian_of`] read.
    fn eval_at(&self, z: V3) -> Evaluated {
        let s = z.norm();
        let (f, df) = if s == 0.0 {
            (0.0, 0.0)
        } else {
            let (_, f, df) = self.shape.eval_in(self.zone, self.stiffness, self.limit, s);
            (f, df)
        };
        Evaluated { z, s, f, df }
    }

    /// ∇Φ at z from the curve evaluated there: minus the friction wrench (N; third entry τ/e).
    fn gradient_of(&self, e: &Evaluated) -> V3 {
        if e.s == 0.0 {
            return V3::zeros();
        }
        e.z * (e.f / e.s)
    }

    /// ∇²Φ at z from the curve evaluated there (3 × 3 symmetric: [xx, xy, xz, yy, yz, zz]).
    fn hessian_of(&self, e: &Evaluated) -> [f64; 6] {
        if self.limit <= 0.0 {
            // A contact without friction (μ = 0) is no term at all.
            return [0.0; 6];
        }
        let (z, s, f, df) = (e.z, e.s, e.f, e.df);
        if s == 0.0 {
            let k = self.stiffness;
            return [k, 0.0, 0.0, k, 0.0, k];
        }
        let n = z / s;
        let t = f / s;
        let r = df - t;
        [
            t + r * n.x * n.x,
            r * n.x * n.y,
            r * n.x * n.z,
            t + r * n.y * n.y,
            r * n.y * n.z,
            t + r * n.z * n.z,
        ]
    }
}

/// What a step reads of one contact at the solution ([`Problem::outcome`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ContactOutcome {
    /// Friction force on the slider (N).
    pub(crate) force: Vector2<f64>,
    /// Friction torque on the slider about the vertical (N·m).
    pub(crate) torque: f64,
    /// Where the wrench lies on the limit surface (0–1).
    pub(crate) utilisation: f64,
    /// The deflection carried to the next step (m; third entry e·twist) and whether it slides.
    pub(crate) deflection: ([f64; 3], bool),
}

/// How a solve stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NewtonSettings {
    /// Converged when the gradient proves the velocities within this of the minimiser (m/s; angular
    /// and spin velocities count through their scale; [`Problem::solve`]).
    pub(crate) tolerance_m_s: f64,
    /// Newton iterations at most.
    pub(crate) max_iterations: usize,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        Self {
            tolerance_m_s: 1e-10,
            max_iterations: 50,
        }
    }
}

/// What a solve found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Solution {
    /// Velocities at the end of the step.
    pub(crate) x: [f64; MAX_DOFS],
    /// Newton iterations taken.
    pub(crate) iterations: usize,
    /// Whether the gradient bound met the tolerance (not when the solve ran out of iterations or
    /// stopped at the bound's rounding floor).
    pub(crate) converged: bool,
}

/// One step's problem. Built afresh each step; the buffers are reused.
#[derive(Debug, Clone)]
pub(crate) struct Problem {
    n: usize,
    h: f64,
    mass: [f64; MAX_DOFS],
    /// 1/M, each taken once when its variable is set (for the stick stiffness).
    inv_mass: [f64; MAX_DOFS],
    x0: [f64; MAX_DOFS],
    external: [f64; MAX_DOFS],
    /// m/s per unit of each variable, for the convergence test.
    scale: [f64; MAX_DOFS],
    /// The contacts' slots: the first `live` are this problem's, the rest kept from earlier
    /// problems so that a contact is written in place (no copy of its rows per step).
    contacts: Vec<Contact>,
    live: usize,
    scalars: Vec<(usize, Huber)>,
    rigidity: f64,
    /// Line-search cache: each contact's slip at the search's start and its rate along the direction.
    line: Vec<(V3, V3)>,
    /// Line-search cache: where terms enter their quadratic zones along the direction (sorted).
    breaks: Vec<f64>,
    /// Each contact's force curve at the velocities of the last gradient (`evaluated_at`, by
    /// bits; `None` when the contacts changed since): the Hessian there and the contact forces
    /// read at the solution reuse it.
    evaluated: Vec<Evaluated>,
    evaluated_at: Option<[u64; MAX_DOFS]>,
    /// Per contact: whether its slip reversed over the last Newton step ([`Self::mark_reversed`]);
    /// empty outside a solve.
    reversed: Vec<bool>,
}

impl Problem {
    /// An empty problem over `n` variables for a step of `h` seconds; contacts get the stick stiffness
    /// `rigidity / λ_max(G M⁻¹ Gᵀ)`.
    pub(crate) fn new(n: usize, h: f64, rigidity_per_s: f64) -> Self {
        assert!(n <= MAX_DOFS, "{n} variables: at most {MAX_DOFS}");
        Self {
            n,
            h,
            mass: [1.0; MAX_DOFS],
            inv_mass: [1.0; MAX_DOFS],
            x0: [0.0; MAX_DOFS],
            external: [0.0; MAX_DOFS],
            scale: [1.0; MAX_DOFS],
            contacts: Vec::new(),
            live: 0,
            scalars: Vec::new(),
            rigidity: rigidity_per_s,
            line: Vec::new(),
            breaks: Vec::new(),
            evaluated: Vec::new(),
            evaluated_at: None,
            reversed: Vec::new(),
        }
    }

    /// Clears the terms and sets the step, keeping the buffers.
    pub(crate) fn reset(&mut self, n: usize, h: f64) {
        assert!(n <= MAX_DOFS, "{n} variables: at most {MAX_DOFS}");
        self.n = n;
        self.h = h;
        self.mass = [1.0; MAX_DOFS];
        self.inv_mass = [1.0; MAX_DOFS];
        self.x0 = [0.0; MAX_DOFS];
        self.external = [0.0; MAX_DOFS];
        self.scale = [1.0; MAX_DOFS];
        self.live = 0;
        self.scalars.clear();
        self.evaluated_at = None;
    }

    /// A body of `mass` (kg) and yaw `inertia` (kg·m²) moving at (vx, vy, ω) at the step's start;
    /// `lever` (m) converts its yaw rate to m/s for the convergence test.
    pub(crate) fn body(&mut self, b: &BodyVars, mass: f64, inertia: f64, v: [f64; 3], lever: f64) {
        for k in 0..3 {
            self.mass[b.first + k] = if k < 2 { mass } else { inertia };
            self.inv_mass[b.first + k] = 1.0 / self.mass[b.first + k];
            self.x0[b.first + k] = v[k];
        }
        self.scale[b.first + 2] = lever;
    }

    /// A wheel's spin of inertia `inertia` (kg·m²) at `omega` (rad/s) at the step's start.
    pub(crate) fn spin(&mut self, s: &SpinVar, inertia: f64, omega: f64) {
        self.mass[s.var] = inertia;
        self.inv_mass[s.var] = 1.0 / inertia;
        self.x0[s.var] = omega;
        self.scale[s.var] = s.radius;
    }

    /// A torque (or force) law on one variable whose potential is the Huber `h` (slope = minus the
    /// generalised force).
    pub(crate) fn scalar(&mut self, var: usize, h: Huber) {
        self.scalars.push((var, h));
    }

    /// An external generalised force on one variable (N or N·m).
    pub(crate) fn push(&mut self, var: usize, force: f64) {
        self.external[var] += force;
    }

    /// Adds a rigid friction contact at world `point` between `slider` and `surface` (`None`: the
    /// fixed desk), optionally through a wheel's spin, with limit `limit_n` = μN: its force is c·u up
    /// to μN, with the stick stiffness c = `rigidity / λ_max(G M⁻¹ Gᵀ)`. Returns its index. Add the
    /// bodies and spins first: the stiffness comes from their masses.
    pub(crate) fn contact(
        &mut self,
        slider: &BodyVars,
        surface: Option<&BodyVars>,
        point: Vector2<f64>,
        spin: Option<&SpinVar>,
        limit_n: f64,
    ) -> usize {
        let k = self.slot();
        let h = self.h;
        let c = &mut self.contacts[k];
        rows(c, self.n, slider, surface, point, spin, 0.0);
        let stick = stick_stiffness_of(&self.inv_mass, self.rigidity, c);
        c.limit = limit_n.max(0.0);
        c.stiffness = stick / h;
        c.shape = ForceShape::Huber;
        c.set_zone();
        c.weight = 1.0;
        c.slip_to_z = h;
        c.scale_rows();
        self.evaluated_at = None;
        k
    }

    /// A slot for a new contact (its index): the next one kept, or a new one.
    fn slot(&mut self) -> usize {
        if self.live == self.contacts.len() {
            self.contacts.push(Contact::EMPTY);
        }
        self.live += 1;
        self.live - 1
    }

    /// This problem's contacts.
    fn live_contacts(&self) -> &[Contact] {
        &self.contacts[..self.live]
    }

    /// The stick stiffness c = `rigidity / λ_max(G M⁻¹ Gᵀ)` of a contact's slip rows (N per m/s): the
    /// lightest direction sets it.
    pub(crate) fn stick_stiffness(
        &self,
        slider: &BodyVars,
        surface: Option<&BodyVars>,
        point: Vector2<f64>,
        spin: Option<&SpinVar>,
    ) -> f64 {
        let mut c = Contact::EMPTY;
        rows(&mut c, self.n, slider, surface, point, spin, 0.0);
        stick_stiffness_of(&self.inv_mass, self.rigidity, &c)
    }

    /// Adds a compliant friction contact with its own [`ContactLaw`] (an O-ring patch): slip rows as
    /// for [`Self::contact`], plus a twist row when the law has a spin lever. Returns its index.
    pub(crate) fn compliant_contact(
        &mut self,
        slider: &BodyVars,
        surface: Option<&BodyVars>,
        point: Vector2<f64>,
        spin: Option<&SpinVar>,
        law: &ContactLaw,
    ) -> usize {
        let k = self.slot();
        let h = self.h;
        let c = &mut self.contacts[k];
        rows(c, self.n, slider, surface, point, spin, law.spin_lever_m);
        let rho = law.renewal;
        debug_assert!(rho > 0.0 && rho <= 1.0, "renewal {rho}");
        c.limit = law.limit_n.max(0.0);
        c.stiffness = law.stiffness_n_per_m;
        c.shape = law.shape;
        c.set_zone();
        // d: the damping time the force law sees beside the spring at the step's end; `carried`:
        // the factor on z₀ in the force law's argument; `kept`: the factor on z₀ in the start
        // deflection of the carried one.
        let (d, carried, kept) = if law.shear_rate_damper {
            // The deflection at the step's end z' = ρ(z₀ + h·u') (implicit Euler of
            // ż = u − |V|z/ℓ), and the force law's argument y = z' + d(z' − z₀)/h
            // = (ρ − d(1 − ρ)/h)·z₀ + ρ(h + d)·u'.
            let d = law.step_damping_time(h);
            (d, rho - d * (1.0 - rho) / h, 1.0)
        } else {
            // y = ρz₀ + ρ(h + τ)u'.
            (law.damping_time_s.max(0.0), rho, rho)
        };
        // The impulse h·F reaches the variables through the weight h/(ρ(h + d)).
        c.slip_to_z = rho * (h + d);
        c.weight = h / c.slip_to_z;
        c.damped_share = d / (h + d);
        c.offset = law.deflection.map(|z| z * carried);
        c.start = law.deflection.map(|z| z * kept);
        c.scale_rows();
        self.evaluated_at = None;
        k
    }

    /// The velocities at the step's start.
    pub(crate) fn start(&self) -> [f64; MAX_DOFS] {
        self.x0
    }

    /// Slip of contact `k` at velocities `x` (m/s): sliding velocity of the slider over the surface
    /// at the contact point, beyond rolling.
    pub(crate) fn slip(&self, k: usize, x: &[f64; MAX_DOFS]) -> Vector2<f64> {
        let c = &self.contacts[k];
        let d = c.dz(x) / c.slip_to_z;
        Vector2::new(d.x, d.y)
    }

    /// Slip of contact `k` at the step's start (m/s).
    pub(crate) fn start_slip(&self, k: usize) -> Vector2<f64> {
        self.slip(k, &self.x0)
    }

    /// Sets contact `k`'s limit (N), e.g. once its stick or slide is known from the start slip.
    pub(crate) fn set_limit(&mut self, k: usize, limit_n: f64) {
        self.contacts[k].limit = limit_n.max(0.0);
        self.contacts[k].set_zone();
        self.evaluated_at = None;
    }

    /// Friction force on contact `k`'s slider at velocities `x` (N).
    #[cfg(test)]
    pub(crate) fn force(&self, k: usize, x: &[f64; MAX_DOFS]) -> Vector2<f64> {
        self.force_of(k, &self.evaluated(k, x))
    }

    fn force_of(&self, k: usize, e: &Evaluated) -> Vector2<f64> {
        let g = -self.contacts[k].gradient_of(e);
        Vector2::new(g.x, g.y)
    }

    /// Everything the step reads of contact `k` at velocities `x` (its force curve evaluated once):
    /// [`Self::force`], [`Self::torque`], [`Self::utilisation`] and [`Self::deflection`].
    /// `cached`: [`Self::is_evaluated_at`]`(x)`, known once for all the contacts of a solution.
    pub(crate) fn outcome_with(
        &self,
        k: usize,
        x: &[f64; MAX_DOFS],
        cached: bool,
    ) -> ContactOutcome {
        let e = if cached {
            self.evaluated[k]
        } else {
            let c = &self.contacts[k];
            c.eval_at(c.z(x))
        };
        ContactOutcome {
            force: self.force_of(k, &e),
            torque: self.torque_of(k, &e),
            utilisation: self.utilisation_of(k, &e),
            deflection: self.deflection_of(k, &e),
        }
    }

    /// Friction torque on contact `k`'s slider about the vertical (N·m; 0 without spin friction).
    fn torque_of(&self, k: usize, e: &Evaluated) -> f64 {
        let c = &self.contacts[k];
        -c.gradient_of(e).z * c.spin_lever
    }

    /// Contact `k`'s deflection at the end of the step for velocities `x` (m; third entry e·twist),
    /// and whether it lies beyond the force's sliding zone (the patch slides). With damping the
    /// force law's argument y is the deflection plus τ times the slip, and the spring's own
    /// deflection z' = (h·y + τ·ρz₀)/(h + τ); with the shear-rate damper y = z' + d(z' − z₀)/h,
    /// d = τ − h, and z' = (h·y + d·z₀)/(h + d); y held to the sliding zone (the slider in series
    /// takes the rest).
    #[cfg(test)]
    pub(crate) fn deflection(&self, k: usize, x: &[f64; MAX_DOFS]) -> ([f64; 3], bool) {
        self.deflection_of(k, &self.evaluated(k, x))
    }

    fn deflection_of(&self, k: usize, e: &Evaluated) -> ([f64; 3], bool) {
        let c = &self.contacts[k];
        let (y, norm) = (e.z, e.s);
        let zone = c.zone();
        let sliding = c.limit > 0.0 && norm >= zone * (1.0 - 1e-12);
        let y = if c.limit > 0.0 && norm > zone {
            y * (zone / norm)
        } else {
            y
        };
        let share = c.damped_share;
        let start = V3::new(c.start[0], c.start[1], c.start[2]);
        let z = y * (1.0 - share) + start * share;
        ([z.x, z.y, z.z], sliding)
    }

    /// Where contact `k`'s wrench lies on its limit surface at velocities `x`:
    /// √((|F|/μN)² + (|τ|/(μN·e))²), 0 inside to 1 on it (0 for a contact without friction).
    #[cfg(test)]
    pub(crate) fn utilisation(&self, k: usize, x: &[f64; MAX_DOFS]) -> f64 {
        self.utilisation_of(k, &self.evaluated(k, x))
    }

    fn utilisation_of(&self, k: usize, e: &Evaluated) -> f64 {
        let c = &self.contacts[k];
        if c.limit <= 0.0 {
            return 0.0;
        }
        c.gradient_of(e).norm() / c.limit
    }

    #[cfg(test)]
    /// Contact `k`'s limit μN (N).
    pub(crate) fn limit(&self, k: usize) -> f64 {
        self.contacts[k].limit
    }

    /// Contact `k`'s force curve at velocities `x`: from the last gradient's evaluation when that
    /// was at exactly `x`.
    #[cfg(test)]
    fn evaluated(&self, k: usize, x: &[f64; MAX_DOFS]) -> Evaluated {
        if self.is_evaluated_at(x) {
            self.evaluated[k]
        } else {
            let c = &self.contacts[k];
            c.eval_at(c.z(x))
        }
    }

    /// Whether the contacts' force curves kept by the last gradient are at exactly `x` (by bits)
    /// and for the contacts as they are.
    pub(crate) fn is_evaluated_at(&self, x: &[f64; MAX_DOFS]) -> bool {
        self.evaluated_at == Some(x.map(f64::to_bits))
    }

    /// ∇f at x into `g`; keeps each contact's force curve at x for the Hessian and the forces.
    fn gradient_into(&mut self, x: &[f64; MAX_DOFS], g: &mut [f64; MAX_DOFS]) {
        for i in 0..self.n {
            g[i] = self.mass[i] * (x[i] - self.x0[i]) - self.h * self.external[i];
        }
        self.evaluated.clear();
        for c in &self.contacts[..self.live] {
            let e = c.eval_at(c.z(x));
            let d = c.gradient_of(&e) * c.weight;
            c.scatter_sized(d, g);
            self.evaluated.push(e);
        }
        self.evaluated_at = Some(x.map(f64::to_bits));
        for (v, s) in &self.scalars {
            g[*v] += self.h * s.slope(x[*v]);
        }
    }

    #[cfg(test)]
    /// The gradient of f (for tests): zero at the solution.
    pub(crate) fn gradient(&mut self, x: &[f64; MAX_DOFS]) -> [f64; MAX_DOFS] {
        let mut g = [0.0; MAX_DOFS];
        self.gradient_into(x, &mut g);
        g
    }

    /// The lower triangle of ∇²f at x (row ≥ column): all that [`cholesky_solve`] reads. The upper
    /// triangle is left at zero.
    ///
    /// A sliding contact marked by [`Self::mark_reversed`] counts with the curvature f/s in every
    /// direction (the quadratic that touches Φ at |z| = s from above, as in iteratively reweighted
    /// least squares) instead of its exact Hessian, which is flat along the slip.
    fn hessian_into(&self, x: &[f64; MAX_DOFS], hm: &mut [[f64; MAX_DOFS]; MAX_DOFS]) {
        for (i, row) in hm.iter_mut().enumerate().take(self.n) {
            row[..=i].fill(0.0);
            row[i] = self.mass[i];
        }
        let cached = self.evaluated_at == Some(x.map(f64::to_bits));
        for (k, c) in self.live_contacts().iter().enumerate() {
            let e = if cached {
                self.evaluated[k]
            } else {
                c.eval_at(c.z(x))
            };
            let hh = if self.reversed.get(k).copied().unwrap_or(false) && e.s > c.zone() {
                let t = e.f / e.s;
                [t, 0.0, 0.0, t, 0.0, t]
            } else {
                c.hessian_of(&e)
            }
            .map(|v| v * c.weight);
            c.add_hessian_sized(hh, hm);
        }
        for (v, s) in &self.scalars {
            hm[*v][*v] += self.h * s.curvature(x[*v]);
        }
    }

    /// Marks the contacts whose deflection at `x` points against the one at `previous` (the last
    /// iteration's start). Such a slip has swung past zero along the last step without entering its
    /// stick zone; with the exact Hessian, flat along the slip, Newton then swings it back and forth
    /// around zero with steps that shrink by a few per cent (142 iterations on one proptest case,
    /// 9 with the mark; `a_slip_swinging_about_zero_converges_in_few_iterations`).
    fn mark_reversed(&mut self, x: &[f64; MAX_DOFS], previous: &[f64; MAX_DOFS]) {
        self.reversed.clear();
        // The deflections at x are the last gradient's when it was taken there (as it is in a solve).
        let cached = self.is_evaluated_at(x);
        for (k, c) in self.contacts[..self.live].iter().enumerate() {
            let z = if cached { self.evaluated[k].z } else { c.z(x) };
            self.reversed.push(z.dot(&c.z(previous)) < 0.0);
        }
    }

    /// Fills the line-search cache for direction `d` from `x`: each contact's deflection and its rate
    /// along d, and the step lengths in (0, 1) at which a sliding contact or a saturated scalar term
    /// enters its stiff zone. There φ' rises steeply (a contact that the Newton model, flat along its
    /// slip, would drive through zero slip), so the search looks at those points first.
    fn start_line(&mut self, x: &[f64; MAX_DOFS], d: &[f64; MAX_DOFS]) {
        self.line.clear();
        self.breaks.clear();
        for c in &self.contacts[..self.live] {
            let (u, du) = (c.z(x), c.dz(d));
            self.line.push((u, du));
            let r = c.zone();
            let (qa, qb, qc) = (du.dot(&du), 2.0 * u.dot(&du), u.dot(&u) - r * r);
            let disc = qb * qb - 4.0 * qa * qc;
            if qc > 0.0 && qa > 0.0 && disc >= 0.0 && qb < 0.0 {
                // The smaller root of qa·t² + qb·t + qc, written without cancellation (qb < 0: the
                // deflection shrinks along the line; otherwise it never enters the zone for t > 0).
                let t = 2.0 * qc / (-qb + disc.sqrt());
                if t > 0.0 && t < 1.0 {
                    self.breaks.push(t);
                }
            }
        }
        for (v, h) in &self.scalars {
            let (y, dy) = (x[*v] - h.center, d[*v]);
            let r = h.limit / h.stiffness;
            if y.abs() > r && dy != 0.0 {
                let t = (y.signum() * r - y) / dy;
                if t > 0.0 && t < 1.0 {
                    self.breaks.push(t);
                }
            }
        }
        self.breaks.sort_by(f64::total_cmp);
    }

    /// φ'(t) = ∇f(x + t·d)·d and φ''(t) = dᵀ∇²f(x + t·d)d along a search direction, from the cache
    /// of [`Self::start_line`].
    fn along(&self, x: &[f64; MAX_DOFS], d: &[f64; MAX_DOFS], t: f64) -> (f64, f64) {
        let (mut s, mut c) = (0.0, 0.0);
        for i in 0..self.n {
            s += (self.mass[i] * (x[i] + t * d[i] - self.x0[i]) - self.h * self.external[i]) * d[i];
            c += self.mass[i] * d[i] * d[i];
        }
        for (k, (u, du)) in self.live_contacts().iter().zip(&self.line) {
            // The force curve evaluated once for the slope and the curvature.
            let e = k.eval_at(u + du * t);
            s += k.weight * k.gradient_of(&e).dot(du);
            let [hxx, hxy, hxz, hyy, hyz, hzz] = k.hessian_of(&e);
            c += k.weight
                * (hxx * du.x * du.x
                    + hyy * du.y * du.y
                    + hzz * du.z * du.z
                    + 2.0 * (hxy * du.x * du.y + hxz * du.x * du.z + hyz * du.y * du.z));
        }
        for (v, h) in &self.scalars {
            let y = x[*v] + t * d[*v];
            s += self.h * h.slope(y) * d[*v];
            c += self.h * h.curvature(y) * d[*v] * d[*v];
        }
        (s, c)
    }

    #[cfg(test)]
    /// Minimises f from the step's start velocities.
    ///
    /// Stops only when the gradient proves the velocities within the tolerance of the minimiser:
    /// f − ½‖x‖²_M is convex, so ‖x − x*‖_M ≤ ‖g‖_{M⁻¹} and each |x_i − x*_i| ≤ √(gᵀM⁻¹g / M_i). (A
    /// small last step proves nothing: a full step from a stiff stick zone into a slide zone is about
    /// h·c/m times shorter than the distance left.) A non-finite gradient is never converged. An
    /// iteration that moves no velocity by more than [`STALL_ULPS`] ulps ends the solve too, converged
    /// only if the bound is met: the bound cannot fall further in f64.
    pub(crate) fn solve(&mut self, settings: &NewtonSettings) -> Solution {
        self.solve_from(&self.x0.clone(), settings)
    }

    /// How far the velocities can be from the minimiser at most, given the gradient there (m/s, through
    /// each variable's scale); NaN if the gradient is not finite.
    fn distance_bound(&self, g: &[f64; MAX_DOFS]) -> f64 {
        let n = self.n;
        let bound: f64 = (0..n).map(|i| g[i] * g[i] / self.mass[i]).sum();
        if !bound.is_finite() {
            return f64::NAN;
        }
        (0..n)
            .map(|i| (bound / self.mass[i]).sqrt() * self.scale[i])
            .fold(0.0, f64::max)
    }

    /// [`Self::solve`] from a guess of the solution (the minimum is the same; a good guess saves
    /// iterations).
    pub(crate) fn solve_from(
        &mut self,
        guess: &[f64; MAX_DOFS],
        settings: &NewtonSettings,
    ) -> Solution {
        let n = self.n;
        let mut x = *guess;
        let mut g = [0.0; MAX_DOFS];
        let mut hm = [[0.0; MAX_DOFS]; MAX_DOFS];
        let mut iterations = 0;
        let mut converged = false;
        // Whether the last iteration's Newton step was within a few ulps of the velocities in every
        // one: the gradient bound is then at its rounding floor (set by the stiffest sticking
        // contacts, about rigidity·h·ε·|u| over a mass), and further iterations only hop between
        // neighbouring floats. (The step taken is not the test: a line search cut short where a
        // contact enters its stiff zone moves little although the next step would go on.)
        let mut stalled = false;
        // The velocities at the iteration's start (after `mark_reversed`, which reads the last
        // iteration's).
        let mut previous = x;
        self.gradient_into(&x, &mut g);
        loop {
            let distance = self.distance_bound(&g);
            if distance <= settings.tolerance_m_s {
                converged = true;
                break;
            }
            if iterations == settings.max_iterations || distance.is_nan() || stalled {
                break;
            }
            iterations += 1;
            self.mark_reversed(&x, &previous);
            previous = x;
            self.hessian_into(&x, &mut hm);
            let mut d = [0.0; MAX_DOFS];
            for i in 0..n {
                d[i] = -g[i];
            }
            if !cholesky_solve(&mut hm, &mut d, n) {
                break;
            }
            // A Newton step within a few ulps of x in every velocity: whatever the line search
            // makes of it, the next iteration starts where this one did, to rounding.
            stalled = (0..n).all(|i| d[i].abs() <= STALL_ULPS * f64::EPSILON * x[i].abs());
            let slope0: f64 = (0..n).map(|i| g[i] * d[i]).sum();
            if slope0 >= 0.0 || slope0.is_nan() {
                // No descent direction although the bound is not met: rounding has the last word.
                break;
            }
            // The full Newton step, kept when it ends within the tolerance or f falls all along it
            // (φ' ≤ 0 on [0, 1], φ' being monotone); its gradient is then the next iteration's.
            let mut y = x;
            for i in 0..n {
                y[i] += d[i];
            }
            self.gradient_into(&y, &mut g);
            let s1: f64 = (0..n).map(|i| g[i] * d[i]).sum();
            if s1 <= 0.0 || self.distance_bound(&g) <= settings.tolerance_m_s {
                x = y;
            } else {
                self.start_line(&x, &d);
                let t = self.line_search(&x, &d, slope0, s1);
                for i in 0..n {
                    x[i] += t * d[i];
                }
                self.gradient_into(&x, &mut g);
            }
        }
        self.reversed.clear();
        Solution {
            x,
            iterations,
            converged,
        }
    }

    /// The step length along `d` when the full step overshot (φ'(1) = `s1` > 0): the minimum along the
    /// line, where the monotone φ'(t) is within [`LINE_SEARCH_SLOPE`] of its start's magnitude (or the
    /// bracket is 1e-12 wide). The zone entries of
    /// [`Self::start_line`] are tried in order until one has φ' ≥ 0, which brackets the root in a
    /// piece where φ' is smooth; there Newton's method on φ' finishes, kept inside the bracket
    /// (bisection when a Newton step would leave it).
    fn line_search(&self, x: &[f64; MAX_DOFS], d: &[f64; MAX_DOFS], slope0: f64, s1: f64) -> f64 {
        let enough = LINE_SEARCH_SLOPE * slope0.abs();
        let (mut a, mut b) = (0.0, 1.0);
        let (mut fa, mut ca) = (slope0, f64::NAN);
        let mut fb = s1;
        for &tb in &self.breaks {
            let (f, c) = self.along(x, d, tb);
            if f.abs() <= enough {
                return tb;
            }
            if f > 0.0 {
                b = tb;
                fb = f;
                break;
            }
            (a, fa, ca) = (tb, f, c);
        }
        // From the bracket's left end by Newton if its curvature is known, else by the secant.
        let mut t = if ca > 0.0 {
            a - fa / ca
        } else {
            a - fa * (b - a) / (fb - fa)
        };
        if !(t > a && t < b) {
            t = 0.5 * (a + b);
        }
        for _ in 0..60 {
            let (ft, ct) = self.along(x, d, t);
            if ft.abs() <= enough || (b - a) < 1e-12 {
                break;
            }
            if ft < 0.0 {
                a = t;
            } else {
                b = t;
            }
            let newton = t - ft / ct;
            t = if ct > 0.0 && newton > a && newton < b {
                newton
            } else {
                0.5 * (a + b)
            };
        }
        t
    }
}

/// Writes the slip rows of a contact into `c` (u = G x, unscaled; its law's fields at their
/// defaults): the slider's velocity at the point minus the surface's, minus the rim speed; with
/// `spin_lever` > 0 a third row e·(ω_slider − ω_surface). `n`: the problem's variable count.
fn rows(
    c: &mut Contact,
    n: usize,
    slider: &BodyVars,
    surface: Option<&BodyVars>,
    point: Vector2<f64>,
    spin: Option<&SpinVar>,
    spin_lever: f64,
) {
    c.n = 0;
    c.ascending = true;
    c.zone = 0.0;
    c.offset = [0.0; 3];
    c.weight = 1.0;
    c.limit = 0.0;
    c.stiffness = 0.0;
    c.shape = ForceShape::Huber;
    c.spin_lever = spin_lever;
    c.slip_to_z = 1.0;
    c.damped_share = 0.0;
    c.start = [0.0; 3];
    // Velocity of a body at the point: (vx − ω·ry, vy + ω·rx), r from its centre.
    #[inline(always)]
    fn body(c: &mut Contact, n: usize, b: &BodyVars, point: Vector2<f64>, sign: f64, lever: f64) {
        let r = point - b.centre;
        c.add(n, b.first, sign, 0.0, 0.0);
        c.add(n, b.first + 1, 0.0, sign, 0.0);
        c.add(n, b.first + 2, -sign * r.y, sign * r.x, sign * lever);
    }
    body(c, n, slider, point, 1.0, spin_lever);
    if let Some(s) = surface {
        body(c, n, s, point, -1.0, spin_lever);
    }
    if let Some(s) = spin {
        c.add(n, s.var, -s.axis.x * s.radius, -s.axis.y * s.radius, 0.0);
    }
}

/// The stick stiffness `rigidity / λ_max(G M⁻¹ Gᵀ)` of a contact's unscaled slip rows (N per m/s),
/// `inv_mass` the problem's 1/M: the lightest direction sets it.
fn stick_stiffness_of(inv_mass: &[f64; MAX_DOFS], rigidity: f64, c: &Contact) -> f64 {
    let (mut wxx, mut wxy, mut wyy) = (0.0, 0.0, 0.0);
    for j in 0..c.n {
        let inv = inv_mass[c.idx[j]];
        wxx += c.gx[j] * c.gx[j] * inv;
        wxy += c.gx[j] * c.gy[j] * inv;
        wyy += c.gy[j] * c.gy[j] * inv;
    }
    let mean = 0.5 * (wxx + wyy);
    let lambda = mean + (0.25 * (wxx - wyy).powi(2) + wxy * wxy).sqrt();
    rigidity / lambda
}

/// Solves H y = b in place (b becomes y) for the leading n × n block of a symmetric positive definite
/// H (overwritten by its Cholesky factor), reading only H's lower triangle. False if H is not
/// positive definite.
fn cholesky_solve(h: &mut [[f64; MAX_DOFS]; MAX_DOFS], b: &mut [f64; MAX_DOFS], n: usize) -> bool {
    // The plant's problems have all MAX_DOFS variables: every loop with its bounds known at
    // compile time (the same operations in the same order).
    if n == MAX_DOFS {
        cholesky_solve_full(h, b)
    } else {
        cholesky_solve_in(h, b, n)
    }
}

// `cholesky_solve_full` spells out the columns and rows of a problem of ten variables.
const _: () = assert!(MAX_DOFS == 10);

/// [`cholesky_solve_in`] at n = [`MAX_DOFS`], each column and row at its index known at compile
/// time, so that every loop is unrolled: the same operations in the same order.
fn cholesky_solve_full(h: &mut [[f64; MAX_DOFS]; MAX_DOFS], b: &mut [f64; MAX_DOFS]) -> bool {
    let factored = factor_column::<0>(h)
        && factor_column::<1>(h)
        && factor_column::<2>(h)
        && factor_column::<3>(h)
        && factor_column::<4>(h)
        && factor_column::<5>(h)
        && factor_column::<6>(h)
        && factor_column::<7>(h)
        && factor_column::<8>(h)
        && factor_column::<9>(h);
    if !factored {
        return false;
    }
    forward_row::<0>(h, b);
    forward_row::<1>(h, b);
    forward_row::<2>(h, b);
    forward_row::<3>(h, b);
    forward_row::<4>(h, b);
    forward_row::<5>(h, b);
    forward_row::<6>(h, b);
    forward_row::<7>(h, b);
    forward_row::<8>(h, b);
    forward_row::<9>(h, b);
    back_row::<9>(h, b);
    back_row::<8>(h, b);
    back_row::<7>(h, b);
    back_row::<6>(h, b);
    back_row::<5>(h, b);
    back_row::<4>(h, b);
    back_row::<3>(h, b);
    back_row::<2>(h, b);
    back_row::<1>(h, b);
    back_row::<0>(h, b);
    true
}

/// Column `J` of the Cholesky factor of a [`MAX_DOFS`]-square H (its pass `j = J` in
/// [`cholesky_solve_in`]); false if H is not positive definite there.
#[inline(always)]
fn factor_column<const J: usize>(h: &mut [[f64; MAX_DOFS]; MAX_DOFS]) -> bool {
    let mut s = h[J][J];
    for k in 0..J {
        s -= h[J][k] * h[J][k];
    }
    if !(s > 0.0 && s.is_finite()) {
        return false;
    }
    let l = s.sqrt();
    h[J][J] = l;
    for i in J + 1..MAX_DOFS {
        let mut s = h[i][J];
        for k in 0..J {
            s -= h[i][k] * h[J][k];
        }
        h[i][J] = s / l;
    }
    true
}

/// Row `I` of the forward substitution L y = b ([`cholesky_solve_in`]'s first solve loop).
#[inline(always)]
fn forward_row<const I: usize>(h: &[[f64; MAX_DOFS]; MAX_DOFS], b: &mut [f64; MAX_DOFS]) {
    let mut s = b[I];
    for k in 0..I {
        s -= h[I][k] * b[k];
    }
    b[I] = s / h[I][I];
}

/// Row `I` of the back substitution Lᵀ x = y ([`cholesky_solve_in`]'s second solve loop).
#[inline(always)]
fn back_row<const I: usize>(h: &[[f64; MAX_DOFS]; MAX_DOFS], b: &mut [f64; MAX_DOFS]) {
    let mut s = b[I];
    for k in I + 1..MAX_DOFS {
        s -= h[k][I] * b[k];
    }
    b[I] = s / h[I][I];
}

/// [`cholesky_solve`] over the leading n × n block.
fn cholesky_solve_in(
    h: &mut [[f64; MAX_DOFS]; MAX_DOFS],
    b: &mut [f64; MAX_DOFS],
    n: usize,
) -> bool {
    for j in 0..n {
        let mut s = h[j][j];
        for k in 0..j {
            s -= h[j][k] * h[j][k];
        }
        if !(s > 0.0 && s.is_finite()) {
            return false;
        }
        let l = s.sqrt();
        h[j][j] = l;
        for i in j + 1..n {
            let mut s = h[i][j];
            for k in 0..j {
                s -= h[i][k] * h[j][k];
            }
            h[i][j] = s / l;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= h[i][k] * b[k];
        }
        b[i] = s / h[i][i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= h[k][i] * b[k];
        }
        b[i] = s / h[i][i];
    }
    true
}

#[cfg(test)]
mod tests {
    //! The textbook cases of Coulomb friction on one body, and the drivetrain law, against their closed
    //! forms.
    use super::*;
    use crate::plant::physics::drivetrain::Drivetrain;
    use crate::plant::physics::params::DrivetrainParams;

    const G: f64 = 9.81;
    const MASS: f64 = 0.3;
    const INERTIA: f64 = 1e-4;
    const MU_S: f64 = 0.6;
    const MU_K: f64 = 0.5;
    const STICK: f64 = 1e-4;
    const H: f64 = 1e-3;
    const RIGIDITY: f64 = 1e9; // the plant's default `implicit.rigidity_per_s`

    /// A block on the desk held by one contact at its centre: (position, velocity) after `steps` steps
    /// under `push` (N), and the largest |F|/μN seen.
    fn block(
        v0: Vector2<f64>,
        push: Vector2<f64>,
        steps: usize,
    ) -> (Vector2<f64>, Vector2<f64>, f64) {
        let b = BodyVars {
            first: 0,
            centre: Vector2::zeros(),
        };
        let mut p = Problem::new(3, H, RIGIDITY);
        let (mut pos, mut v) = (Vector2::zeros(), v0);
        let mut worst = 0.0f64;
        for _ in 0..steps {
            p.reset(3, H);
            p.body(&b, MASS, INERTIA, [v.x, v.y, 0.0], 0.05);
            p.push(0, push.x);
            p.push(1, push.y);
            let k = p.contact(&b, None, Vector2::zeros(), None, MU_S * MASS * G);
            if p.start_slip(k).norm() > STICK {
                p.set_limit(k, MU_K * MASS * G);
            }
            let s = p.solve(&NewtonSettings::default());
            assert!(s.converged, "{s:?}");
            worst = worst.max(p.force(k, &s.x).norm() / p.limit(k));
            v = Vector2::new(s.x[0], s.x[1]);
            pos += v * H;
        }
        (pos, v, worst)
    }

    #[test]
    fn a_push_below_the_static_limit_does_not_move_the_block() {
        // 95 % of μ_s·N, diagonally.
        let push = Vector2::new(1.0, 1.0).normalize() * 0.95 * MU_S * MASS * G;
        let (pos, _, worst) = block(Vector2::zeros(), push, 2000);
        eprintln!(
            "pushed at 95 % of μ_s·N: drifted {:.3e} m in 2 s",
            pos.norm()
        );
        // Creep F/c with c = rigidity·m: 5.6e-9 m/s, so ≈1.1e-8 m in 2 s.
        // Requirement: below 1e-5 m per simulated second; the creep is 2000 times less.
        assert!(pos.norm() / 2.0 < 1e-5, "drifted {} m", pos.norm());
        assert!(pos.norm() < 2.0 * 1.2e-8, "drifted {} m", pos.norm());
        assert!(worst < 1.0, "{worst}");
    }

    #[test]
    fn a_released_block_stops_after_v2_over_2_mu_g() {
        for (v0, dir) in [
            (0.5, Vector2::x()),
            (0.8, Vector2::new(1.0, 1.0).normalize()),
            (0.3, Vector2::new(-3.0, 4.0) / 5.0),
        ] {
            let (pos, v, worst) = block(dir * v0, Vector2::zeros(), 1000);
            let expected = v0 * v0 / (2.0 * MU_K * G);
            assert!(v.norm() < 1e-9, "still moving at {v}");
            let err = (pos.norm() - expected).abs() / expected;
            assert!(err < 0.02, "v0 = {v0}: {} m vs {expected} m", pos.norm());
            // What is left is the time discretisation: the semi-implicit position update falls short
            // by v0·h/2.
            assert!(
                (expected - pos.norm() - 0.5 * v0 * H).abs() < 0.01 * v0 * H,
                "v0 = {v0}: {} m vs {expected} m",
                pos.norm()
            );
            // Straight: no sideways drift.
            assert!((pos.normalize() - dir).norm() < 1e-9);
            assert!(worst <= 1.0 + 1e-12, "{worst}");
        }
    }

    #[test]
    fn a_diagonal_push_above_the_limit_slides_with_mu_k_n() {
        let dir = Vector2::new(1.0, 1.0).normalize();
        let push = dir * 1.5 * MU_S * MASS * G;
        let (_, v, worst) = block(Vector2::zeros(), push, 500);
        // After 0.5 s: a = (1.5 μ_s − μ_k) g along the push.
        let expected = (1.5 * MU_S - MU_K) * G * 0.5;
        assert!(
            (v.norm() - expected).abs() < 1e-3 * expected,
            "{v} vs {expected}"
        );
        assert!((v.normalize() - dir).norm() < 1e-9);
        // The force is on its circle, never outside it, along the diagonal too.
        assert!(worst <= 1.0 + 1e-12, "{worst}");
    }

    #[test]
    fn the_slide_force_is_mu_n_against_the_end_of_step_slip() {
        // A block sliding along x pushed sideways: the force must oppose the slip it ends the step with.
        let b = BodyVars {
            first: 0,
            centre: Vector2::zeros(),
        };
        let mut p = Problem::new(3, H, RIGIDITY);
        p.body(&b, MASS, INERTIA, [0.1, 0.0, 0.0], 0.05);
        p.push(1, 2.0);
        let k = p.contact(&b, None, Vector2::zeros(), None, MU_K * MASS * G);
        let s = p.solve(&NewtonSettings::default());
        let (u, f) = (p.slip(k, &s.x), p.force(k, &s.x));
        assert!((f.norm() - p.limit(k)).abs() < 1e-12 * p.limit(k));
        assert!((f.normalize() + u.normalize()).norm() < 1e-12, "{f} vs {u}");
        // And the step is implicit Euler: M Δv = h (push + F).
        let dv = Vector2::new(s.x[0] - 0.1, s.x[1]);
        let impulse = (Vector2::new(0.0, 2.0) + f) * H;
        assert!((dv * MASS - impulse).norm() < 1e-12, "{dv} vs {impulse}");
    }

    proptest::proptest! {
        #[test]
        fn the_solution_is_the_minimum_to_the_tolerance(
            v in proptest::collection::vec(-0.2..0.2f64, 10),
            points in proptest::collection::vec((-0.1..0.1f64, -0.1..0.1f64, 0.0..2.0f64), 3..9),
            cmd in proptest::collection::vec(-20.0..20.0f64, 2),
        ) {
            let mut v = v;
            v[6] *= 50.0; // spins of up to 10 rad/s
            v[7] *= 50.0;
            let (mut p, ks) = two_bodies(&v, &points, &cmd);
            // Ten times the default tolerance: at 1e-10 m/s some cases sit at the bound's rounding
            // floor (`a_solve_at_its_rounding_floor_stops_and_says_so`; the plant's default is
            // 1e-8).
            let settings = NewtonSettings {
                tolerance_m_s: 1e-9,
                ..NewtonSettings::default()
            };
            let sol = p.solve(&settings);
            proptest::prop_assert!(sol.converged, "{sol:?}");
            // Independently of the solver's own stop: f − ½‖x‖²_M is convex, so the distance to the
            // minimiser is at most √(gᵀM⁻¹g / M_i) in each variable (here with the masses and levers
            // of `two_bodies`).
            let g = p.gradient(&sol.x);
            let j = drive().inertia();
            let mass = [0.3, 0.3, 3e-4, 4.5e-3, 4.5e-3, 4.7e-5, j, j];
            let scale = [1.0, 1.0, 0.05, 1.0, 1.0, 0.17, 0.012, 0.011];
            let bound: f64 = (0..8).map(|i| g[i] * g[i] / mass[i]).sum();
            for i in 0..8 {
                let off = (bound / mass[i]).sqrt() * scale[i];
                proptest::prop_assert!(off <= settings.tolerance_m_s, "variable {i}: {off:e} m/s");
            }
            // And the forces are Coulomb's: μN against the slip where it clearly slips.
            for &k in &ks {
                let (u, f) = (p.slip(k, &sol.x), p.force(k, &sol.x));
                if p.limit(k) > 0.0 && u.norm() * 1e6 > p.limit(k) {
                    proptest::prop_assert!((f.norm() - p.limit(k)).abs() <= 1e-9 * p.limit(k));
                    proptest::prop_assert!((f.normalize() + u.normalize()).norm() < 1e-9);
                }
            }
        }
    }

    #[test]
    fn leaving_a_stick_zone_by_a_short_step_is_not_convergence() {
        // A block pushed beyond its limit, ending the step sliding just beyond the stick zone
        // (slip r + δ, r = L/c), solved from a guess just inside the zone: there the Newton step is
        // h·c/m times shorter than the distance left, so a "small last step" stop would end far from
        // the answer (it did, by δ, before the stop became the gradient bound).
        let b = BodyVars {
            first: 0,
            centre: Vector2::zeros(),
        };
        let (limit, push) = (MU_K * MASS * G, 2.0 * MU_K * MASS * G);
        let r = limit / (RIGIDITY * MASS);
        for delta in [1e-7, 1e-6, 1e-5] {
            let v_end = r + delta;
            let v0 = v_end - H * (push - limit) / MASS;
            let mut p = Problem::new(3, H, RIGIDITY);
            p.body(&b, MASS, INERTIA, [v0, 0.0, 0.0], 0.05);
            p.push(0, push);
            p.contact(&b, None, Vector2::zeros(), None, limit);
            let mut guess = p.start();
            guess[0] = r - 1e-12;
            let sol = p.solve_from(&guess, &NewtonSettings::default());
            assert!(sol.converged, "{sol:?}");
            assert!(
                (sol.x[0] - v_end).abs() < 1e-9,
                "δ = {delta}: {} vs {v_end}",
                sol.x[0]
            );
        }
    }

    /// The proptest below's case that made Newton zigzag (steps of 1e-5, 50 iterations) while damped
    /// steps stopped at 1 % of the slope instead of the minimum along the line.
    #[test]
    fn the_unrolled_cholesky_solve_is_the_general_one_to_the_bit() {
        // Symmetric positive definite matrices of ten variables, of the spread of the plant's
        // (masses from 1e-4 to 0.3 plus stiff contact terms), and one that is not.
        let mut next = uniform(7);
        let mut next = move || next() - 0.5;
        for case in 0..200 {
            let g: Vec<[f64; MAX_DOFS]> = (0..6)
                .map(|_| std::array::from_fn(|_| next() * 10f64.powi(case % 5)))
                .collect();
            let mut h = [[0.0; MAX_DOFS]; MAX_DOFS];
            for i in 0..MAX_DOFS {
                for j in 0..=i {
                    h[i][j] = g.iter().map(|r| r[i] * r[j]).sum::<f64>();
                }
                h[i][i] += [0.3, 0.3, 1e-4, 4.5e-3, 4.5e-3, 3e-5, 1e-4, 1e-4, 1e-4, 1e-4][i];
            }
            if case == 199 {
                h[4][4] = -1.0;
            }
            let b: [f64; MAX_DOFS] = std::array::from_fn(|_| next());
            let (mut h1, mut b1, mut h2, mut b2) = (h, b, h, b);
            let ok1 = cholesky_solve(&mut h1, &mut b1, MAX_DOFS);
            let ok2 = cholesky_solve_in(&mut h2, &mut b2, std::hint::black_box(MAX_DOFS));
            assert_eq!(ok1, ok2, "case {case}");
            assert_eq!(ok1, case != 199, "case {case}");
            if ok1 {
                assert_eq!(b1.map(f64::to_bits), b2.map(f64::to_bits), "case {case}");
                assert_eq!(
                    h1.map(|r| r.map(f64::to_bits)),
                    h2.map(|r| r.map(f64::to_bits))
                );
            }
        }
    }

    #[test]
    fn the_fixed_size_contact_maps_are_the_general_ones_to_the_bit() {
        // The contacts of 3, 4 and 7 variables (a body; a body and a spin; two bodies and a spin)
        // go through loops of a size known at compile time: their deflection, gradient and Hessian
        // parts must be the general loops' bits.
        let points = [
            (0.03, 0.02, 0.4),
            (-0.03, -0.02, 0.3),
            (0.05, -0.07, 0.2),
            (0.031, -0.021, 0.4),
            (-0.029, 0.019, 0.3),
            (-0.05, 0.07, 0.2),
        ];
        let v = [1e-3, -2e-3, 0.03, 4e-4, 5e-4, -0.01, 0.7, -0.4];
        let (p, _) = two_bodies(&v, &points, &[0.5, -0.3]);
        let x: [f64; MAX_DOFS] = std::array::from_fn(|i| 0.37 * (i as f64) - 1.1);
        let hh = [2.0, -0.3, 0.1, 1.5, 0.2, 0.7];
        let d = V3::new(0.3, -1.7, 0.9);
        let sizes: Vec<usize> = p.live_contacts().iter().map(|c| c.n).collect();
        assert!([3, 4, 7].iter().all(|n| sizes.contains(n)), "{sizes:?}");
        for c in p.live_contacts() {
            let bits = |z: V3| [z.x, z.y, z.z].map(f64::to_bits);
            let start = V3::new(c.offset[0], c.offset[1], c.offset[2]);
            assert_eq!(bits(c.z(&x)), bits(c.accumulate_any(start, &x)));
            assert_eq!(bits(c.dz(&x)), bits(c.accumulate_any(V3::zeros(), &x)));
            let (mut g1, mut g2) = ([0.1; MAX_DOFS], [0.1; MAX_DOFS]);
            c.scatter_sized(d, &mut g1);
            c.scatter_any(d, &mut g2);
            assert_eq!(g1.map(f64::to_bits), g2.map(f64::to_bits));
            let (mut h1, mut h2) = ([[0.2; MAX_DOFS]; MAX_DOFS], [[0.2; MAX_DOFS]; MAX_DOFS]);
            c.add_hessian_sized(hh, &mut h1);
            c.add_hessian_any(hh, &mut h2);
            assert_eq!(
                h1.map(|r| r.map(f64::to_bits)),
                h2.map(|r| r.map(f64::to_bits))
            );
            assert_ne!(h1, [[0.2; MAX_DOFS]; MAX_DOFS]);
        }
    }

    #[test]
    fn a_hard_case_converges() {
        let v = [
            -0.02822, 0.12155, 0.07168, 0.01580, -0.17609, 0.09718, 1.17557, 1.17557,
        ];
        let points = [
            (0.02922, -0.01095, 1.81387),
            (-0.02190, 0.02433, 0.80172),
            (0.01435, 0.0, 0.60982),
            (0.01292, -0.03023, 1.20410),
            (0.0, 0.0, 0.00529),
            (0.01674, 0.0, 0.0),
            (0.0, -0.08559, 1.93641),
            (-0.00902, -0.04620, 0.53808),
        ];
        let (p, _) = two_bodies(&v, &points, &[13.11384, -19.77688]);
        let mut p = p;
        let sol = p.solve(&NewtonSettings::default());
        assert!(sol.converged && sol.iterations <= 20, "{sol:?}");
    }

    /// A case whose gradient bound cannot reach 1e-10 m/s in f64 (3 of 200 000 drawn from the
    /// proptest's ranges): from iteration 8 Newton moves the velocities by an ulp or two and the
    /// bound stays between 1.06e-10 and 1.27e-10, its rounding floor (from the stiff stick terms:
    /// rigidity·h·ε·|u| over the sheet's inertia). The solve must stop there rather than run out its
    /// iterations, and must not call it converged.
    #[test]
    fn a_solve_at_its_rounding_floor_stops_and_says_so() {
        let v = [
            0.10738304884743455,
            -0.176509080849126,
            -0.14610111749780108,
            0.08114778747172302,
            -0.12758758670675335,
            0.10923395174156797,
            -4.994771106161484,
            5.6564275949266465,
        ];
        let points = [
            (
                -0.009909652647230913,
                -0.05389042365128216,
                1.7932304964337276,
            ),
            (
                -0.07503705910731458,
                0.02226831777059006,
                1.6413809775962216,
            ),
            (
                0.03999588827787118,
                -0.06899723002583256,
                1.0020937812149981,
            ),
            (0.016635282243480543, 0.05001675094010377, 0.457564508133842),
            (
                -0.02349180787237451,
                -0.0541688001696852,
                0.24071367442010017,
            ),
            (
                -0.08936339812537973,
                -0.05378141814609592,
                1.077304106704228,
            ),
            (
                -0.04001173703715904,
                -0.05959799012252753,
                1.590921650201287,
            ),
        ];
        let cmd = [-12.743100604376934, 2.6990307372588553];
        let (mut p, _) = two_bodies(&v, &points, &cmd);
        let tight = NewtonSettings {
            tolerance_m_s: 1e-10,
            max_iterations: 50,
        };
        let sol = p.solve(&tight);
        assert!(!sol.converged && sol.iterations < 20, "{sol:?}");
        let g = p.gradient(&sol.x);
        let floor = p.distance_bound(&g);
        assert!(floor > 1e-10 && floor < 1e-9, "{floor:e}");
        // A tolerance above the floor converges, to the same velocities (within 1e-8 in each).
        let loose = NewtonSettings {
            tolerance_m_s: 1e-9,
            ..tight
        };
        let sol2 = p.solve(&loose);
        assert!(sol2.converged && sol2.iterations <= 12, "{sol2:?}");
        for i in 0..8 {
            assert!((sol.x[i] - sol2.x[i]).abs() < 1e-8, "variable {i}");
        }
    }

    /// Two saved proptest cases in which a robot–sheet contact's slip swings about zero, shrinking by
    /// a few per cent a swing, until it sticks: 58 and 142 Newton iterations with the exact Hessian
    /// (the plant stops at 50), 12 and 9 with swung contacts marked (`Problem::mark_reversed`).
    #[test]
    fn a_slip_swinging_about_zero_converges_in_few_iterations() {
        let cases = [
            (
                [
                    -0.1889142262624803,
                    0.19851830407440807,
                    -0.13664677291729826,
                    0.08965500479586254,
                    -0.048539977675292584,
                    -0.10414416837807289,
                    -0.04888574230394808 * 50.0,
                    0.1554871596790791 * 50.0,
                ],
                [
                    (
                        -0.09266968153157072,
                        -0.03903924884048279,
                        0.9808953248440413,
                    ),
                    (-0.03873529460237834, 0.07427133390054551, 1.311044740313436),
                    (0.0, 0.0, 1.4066621229338045),
                    (
                        0.09575311263752666,
                        -0.02995996712228291,
                        0.5344353010156292,
                    ),
                    (0.0729927977690968, -0.0310080933686244, 1.5940558360690853),
                    (-0.09022749911624073, 0.0, 1.4279026234201893),
                    (0.06165891897457469, 0.06146523687208155, 1.4891073083482718),
                ],
                [-15.50274463042297, 5.858488394379524],
            ),
            (
                [
                    0.06017691502500461,
                    0.06964701127366058,
                    0.05562458113329064,
                    -0.1588061427405778,
                    0.15265379670613977,
                    0.14469819672817003,
                    -0.0866268324129286 * 50.0,
                    0.15310102881065468 * 50.0,
                ],
                [
                    (
                        -0.010053020831112881,
                        0.08425492381613442,
                        1.7170108345894604,
                    ),
                    (0.04002324961874632, 0.03686554196095126, 1.3330368651717832),
                    (
                        -0.05386854897065805,
                        -0.050868655252237806,
                        0.12290892584653022,
                    ),
                    (
                        -0.035662862764952015,
                        0.048181475045028684,
                        0.9295777611405649,
                    ),
                    (
                        -0.06405054403534492,
                        0.020326604005744143,
                        0.1646627506204134,
                    ),
                    (
                        0.08969566775907785,
                        -0.05913934514809505,
                        1.8496181089671717,
                    ),
                    (0.0949433533858745, -0.08031202283681647, 0.5665344701257673),
                ],
                [-12.892486050014943, -0.6779669851546425],
            ),
        ];
        for (i, (v, points, cmd)) in cases.iter().enumerate() {
            let (mut p, _) = two_bodies(v, points, cmd);
            let sol = p.solve(&NewtonSettings::default());
            assert!(sol.converged && sol.iterations <= 15, "case {i}: {sol:?}");
        }
    }

    /// 20 000 problems drawn (from a fixed seed) from the proptest's ranges all converge to 1e-9 m/s,
    /// none in more than 25 Newton iterations, 6.99 on average. With the exact Hessian throughout the
    /// mean is 7.57 (and the worst 21; 37 in 200 000, against 21 with the mark).
    #[test]
    fn drawn_problems_converge_in_few_iterations() {
        let mut next = uniform(1);
        let settings = NewtonSettings {
            tolerance_m_s: 1e-9,
            ..NewtonSettings::default()
        };
        let (n, mut total, mut worst) = (20_000, 0, 0);
        for case in 0..n {
            let mut v: Vec<f64> = (0..8).map(|_| 0.4 * next() - 0.2).collect();
            v[6] *= 50.0;
            v[7] *= 50.0;
            let m = 3 + (next() * 6.0) as usize;
            let points: Vec<(f64, f64, f64)> = (0..m)
                .map(|_| (0.2 * next() - 0.1, 0.2 * next() - 0.1, 2.0 * next()))
                .collect();
            let cmd = [40.0 * next() - 20.0, 40.0 * next() - 20.0];
            let (mut p, _) = two_bodies(&v, &points, &cmd);
            let sol = p.solve(&settings);
            assert!(sol.converged, "case {case}: {sol:?}");
            total += sol.iterations;
            worst = worst.max(sol.iterations);
        }
        let mean = total as f64 / n as f64;
        eprintln!("mean {mean:.3}, worst {worst}");
        assert!(worst <= 25 && mean < 7.3, "mean {mean:.2}, worst {worst}");
    }

    /// Uniform numbers in [0, 1) from `seed` (a 64-bit linear congruential generator's top 53 bits).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// A heavy and a light body (robot and sheet) and two spins; contacts robot–sheet (through a spin),
    /// robot–desk and sheet–desk at the given points (x, y, limit), in turn.
    fn two_bodies(v: &[f64], points: &[(f64, f64, f64)], cmd: &[f64]) -> (Problem, Vec<usize>) {
        let robot = BodyVars {
            first: 0,
            centre: Vector2::new(0.01, -0.02),
        };
        let sheet = BodyVars {
            first: 3,
            centre: Vector2::zeros(),
        };
        let spins = [
            SpinVar {
                var: 6,
                axis: Vector2::new(0.6, 0.8),
                radius: 0.012,
            },
            SpinVar {
                var: 7,
                axis: Vector2::new(-0.8, 0.6),
                radius: 0.011,
            },
        ];
        let mut p = Problem::new(8, H, RIGIDITY);
        p.body(&robot, 0.3, 3e-4, [v[0], v[1], v[2]], 0.05);
        p.body(&sheet, 4.5e-3, 4.7e-5, [v[3], v[4], v[5]], 0.17);
        let d = drive();
        for (k, (s, c)) in spins.iter().zip(cmd).enumerate() {
            spin_problem(&mut p, &d, s, v[6 + k], *c);
        }
        let mut ks = Vec::new();
        for (i, (x, y, limit)) in points.iter().enumerate() {
            let at = Vector2::new(*x, *y);
            ks.push(match i % 3 {
                0 => p.contact(&robot, Some(&sheet), at, Some(&spins[i / 3 % 2]), *limit),
                1 => p.contact(&robot, None, at, Some(&spins[i / 3 % 2]), *limit),
                _ => p.contact(&sheet, None, at, None, 0.01 * limit),
            });
        }
        (p, ks)
    }

    fn drive() -> Drivetrain {
        Drivetrain {
            radius_m: 0.012,
            params: DrivetrainParams::default(),
        }
    }

    /// One spin variable with the closed-form law's servo and threshold terms (`drivetrain::solve`).
    fn spin_problem(p: &mut Problem, d: &Drivetrain, s: &SpinVar, omega: f64, cmd: f64) {
        let q = d.params;
        p.spin(s, d.inertia(), omega);
        p.scalar(
            s.var,
            Huber {
                center: cmd,
                stiffness: d.servo_gain(),
                limit: q.stall_torque_nm,
            },
        );
        p.scalar(
            s.var,
            Huber {
                center: 0.0,
                stiffness: RIGIDITY * d.inertia(),
                limit: q.threshold_torque_nm,
            },
        );
    }

    #[test]
    fn a_free_wheel_spins_as_the_drivetrain_law_says() {
        let d = drive();
        let s = SpinVar {
            var: 0,
            axis: Vector2::x(),
            radius: d.radius_m,
        };
        let mut p = Problem::new(1, H, RIGIDITY);
        // From rest through saturation, servo, a reversal and below the threshold.
        let mut omega = 0.0;
        let creep = d.params.threshold_torque_nm / (RIGIDITY * d.inertia());
        for (i, cmd) in [10.0, 10.0, 40.0, -5.0, 5e-4, 0.0]
            .iter()
            .flat_map(|c| std::iter::repeat_n(*c, 50))
            .enumerate()
        {
            p.reset(1, H);
            spin_problem(&mut p, &d, &s, omega, cmd);
            let sol = p.solve(&NewtonSettings::default());
            assert!(sol.converged, "step {i}: {sol:?}");
            let (expected, _) = d.solve(omega, cmd, 0.0, H);
            // The threshold's stick is a stiff spring here (creep τ_c/c), exact in `drivetrain`.
            assert!(
                (sol.x[0] - expected).abs() <= 2.0 * creep,
                "step {i}: {} vs {expected}",
                sol.x[0]
            );
            omega = expected;
        }
    }

    #[test]
    fn a_wheel_on_the_desk_and_its_spin_satisfy_the_drivetrain_law_together() {
        // A robot (one body) on one wheel at its centre rolling along x, commanded from rest.
        let d = drive();
        let b = BodyVars {
            first: 0,
            centre: Vector2::zeros(),
        };
        let s = SpinVar {
            var: 3,
            axis: Vector2::x(),
            radius: d.radius_m,
        };
        let mut p = Problem::new(4, H, RIGIDITY);
        let (mut v, mut omega) = ([0.0; 3], 0.0);
        for step in 0..300 {
            p.reset(4, H);
            p.body(&b, MASS, INERTIA, v, 0.05);
            spin_problem(&mut p, &d, &s, omega, 8.0);
            let k = p.contact(&b, None, Vector2::zeros(), Some(&s), 0.9 * MASS * G);
            let sol = p.solve(&NewtonSettings::default());
            assert!(sol.converged);
            let f = p.force(k, &sol.x);
            // The spin is what the closed-form law gives for the force that acted on the wheel.
            let (expected, _) = d.solve(omega, 8.0, f.x, H);
            let creep = p.slip(k, &sol.x).norm();
            assert!(
                (sol.x[3] - expected).abs() < 1e-6 * (1.0 + expected.abs()),
                "step {step}: {} vs {expected} (F = {f}, slip {creep})",
                sol.x[3]
            );
            // The body is pushed by that force: M Δv = h F.
            let residual = (MASS * (sol.x[0] - v[0]) - H * f.x).abs();
            // To the solve's stop: within 1e-10 m/s of the minimiser, an impulse of MASS·1e-10.
            assert!(residual < MASS * 1e-10, "step {step}: {residual:e}");
            v = [sol.x[0], sol.x[1], sol.x[2]];
            omega = sol.x[3];
        }
        // It ends rolling at the servo's speed without slip.
        assert!((v[0] - omega * d.radius_m).abs() < 1e-6, "{v:?} {omega}");
    }
}

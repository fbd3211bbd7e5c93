//! Batched sphere–sphere contact kernel: [`contact_hertz::ContactKinematics::sphere_sphere`]
//! followed by [`contact_hertz::contact_force`], evaluated for [`LANES`] contacts at a time in
//! lane arrays that the compiler maps onto SIMD registers.
//!
//! Every lane performs **the same IEEE operations in the same order** as the scalar reference
//! (branches become per-lane selects of values computed by the same expressions, or branches
//! on "any/all lanes"), so each contact's force, torques and history are **bitwise identical**
//! to `contact_force(&coef, &ContactKinematics::sphere_sphere(..).unwrap(), &mut h, dt)`,
//! except that a zero may carry the other sign (β = 0 gives γ = −0 here, +0 there; zeros of
//! either sign compare equal and never change a non-zero result). The property test
//! `kernel_matches_contact_force_bitwise` (tests/contacts_kernel.rs) pins this, so a change of
//! the contact law in contact-hertz cannot silently diverge from this copy. Only the
//! instruction count differs (no per-contact struct marshalling, SIMD lanes).
//!
//! [`LANES`] = 4. The kernel is compiled into `contacts::ChunkPass`, which pulp's runtime
//! dispatch builds once per x86 instruction set: with AVX2 (x86-64-v3) a lane array is one
//! ymm register, with plain SSE2 two xmm registers, whose independent halves keep the divider
//! busy through the chain of dependent square roots and divisions (|d|, √(R*δ), √(S_n m*),
//! 1/|ω_rel|). Measured on the settled 8000-sphere deck (Sapphire Rapids): SSE2 4 lanes
//! ≈ 8 % of the contact step faster than 2 lanes; AVX2 4 lanes ≈ 7 % of the whole step faster
//! than SSE2; AVX2 8 lanes and AVX-512 (pulp's `x86-v4`) slower than AVX2 4 lanes. Rust never
//! contracts a multiply and an add into an FMA by itself, so the bits are the same on every
//! instruction set.

use contact_hertz::PairCoefficients;
use glam::DVec3;
use std::array::from_fn;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Contacts evaluated together (module docs).
pub(crate) const LANES: usize = 4;

/// `√(5/6)` exactly as contact-hertz's damping prefactor.
const SQRT_FIVE_SIXTHS: f64 = 0.912_870_929_175_276_9;

/// One f64 per lane.
#[derive(Clone, Copy, Debug)]
struct F([f64; LANES]);

/// One bool per lane.
#[derive(Clone, Copy, Debug)]
struct M([bool; LANES]);

impl F {
    #[inline(always)]
    fn splat(v: f64) -> F {
        F([v; LANES])
    }
    #[inline(always)]
    fn sqrt(self) -> F {
        F(self.0.map(f64::sqrt))
    }
    #[inline(always)]
    fn abs(self) -> F {
        F(self.0.map(f64::abs))
    }
    #[inline(always)]
    fn gt(self, o: F) -> M {
        M(from_fn(|l| self.0[l] > o.0[l]))
    }
    #[inline(always)]
    fn select(m: M, a: F, b: F) -> F {
        F(from_fn(|l| if m.0[l] { a.0[l] } else { b.0[l] }))
    }
}

impl M {
    #[inline(always)]
    fn and(self, o: M) -> M {
        M(from_fn(|l| self.0[l] && o.0[l]))
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().any(|&b| b)
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0.iter().all(|&b| b)
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F {
            type Output = F;
            #[inline(always)]
            fn $f(self, o: F) -> F {
                F(from_fn(|l| self.0[l] $op o.0[l]))
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl Neg for F {
    type Output = F;
    #[inline(always)]
    fn neg(self) -> F {
        F(self.0.map(|v| -v))
    }
}

/// A vector per lane, with glam's operation order (`dot = (x x') + (y y') + (z z')`, glam's
/// `cross`).
#[derive(Clone, Copy, Debug)]
struct V {
    x: F,
    y: F,
    z: F,
}

impl V {
    #[inline(always)]
    fn from_vecs(v: &[DVec3; LANES]) -> V {
        V {
            x: F(from_fn(|l| v[l].x)),
            y: F(from_fn(|l| v[l].y)),
            z: F(from_fn(|l| v[l].z)),
        }
    }
    #[inline(always)]
    fn lane(&self, l: usize) -> DVec3 {
        DVec3::new(self.x.0[l], self.y.0[l], self.z.0[l])
    }
    #[inline(always)]
    fn add(self, o: V) -> V {
        V {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
    #[inline(always)]
    fn sub(self, o: V) -> V {
        V {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
    #[inline(always)]
    fn scale(self, s: F) -> V {
        V {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    #[inline(always)]
    fn dot(self, o: V) -> F {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }
    #[inline(always)]
    fn cross(self, o: V) -> V {
        V {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }
    #[inline(always)]
    fn select(m: M, a: V, b: V) -> V {
        V {
            x: F::select(m, a.x, b.x),
            y: F::select(m, a.y, b.y),
            z: F::select(m, a.z, b.z),
        }
    }
    #[inline(always)]
    fn zero() -> V {
        V {
            x: F::splat(0.0),
            y: F::splat(0.0),
            z: F::splat(0.0),
        }
    }
}

/// Per-sphere inputs of a contact, packed (one bounds check and a few cache lines per sphere).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Row {
    /// Centre.
    pub x: DVec3,
    /// Velocity.
    pub v: DVec3,
    /// Angular velocity.
    pub w: DVec3,
    /// Radius.
    pub r: f64,
    /// Mass.
    pub m: f64,
    /// Material index.
    pub mat: u32,
}

/// Centre and radius of a sphere, one aligned half cache line (the candidate test's data).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct Sphere4 {
    /// Centre.
    pub x: DVec3,
    /// Radius.
    pub r: f64,
}

/// Per-sphere inputs of the kernel, indexed by slot.
pub(crate) struct SphereData<'a> {
    /// Packed kinematics.
    pub rows: &'a [Row],
    /// Pair coefficients, `coef[mat_a * n_mat + mat_b]`.
    pub coef: &'a [PairCoefficients],
    /// Number of materials.
    pub n_mat: usize,
}

/// Per-pair constants of the current neighbour list (exactly as `sphere_sphere` forms them),
/// computed at each rebuild instead of two divisions per contact and step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct PairConst {
    /// Effective radius `R* = r_i r_j / (r_i + r_j)`.
    pub r_eff: f64,
    /// Effective mass `m* = m_i m_j / (m_i + m_j)`.
    pub m_eff: f64,
    /// `1 / min(r_i, r_j)` (for the overlap statistic).
    pub inv_r_min: f64,
}

impl PairConst {
    /// The constants of a pair (first member i, second j).
    pub fn new(r_i: f64, r_j: f64, m_i: f64, m_j: f64) -> Self {
        let rsum = r_i + r_j;
        Self {
            r_eff: r_i * r_j / rsum,
            m_eff: m_i * m_j / (m_i + m_j),
            inv_r_min: 1.0 / r_i.min(r_j),
        }
    }
}

/// One touching pair: first and second slot, its history and where to write it back.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Active {
    /// Slot of the first member.
    pub s: u32,
    /// Slot of the second member.
    pub t: u32,
    /// Index of the pair's tangential history.
    pub h: u32,
    /// The history before this step.
    pub hist: DVec3,
}

/// Outputs of one evaluated contact (as [`contact_hertz::ContactForce`]'s fields).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct PairOut {
    /// Force on the first sphere.
    pub force: DVec3,
    /// Torque on the first sphere.
    pub torque_i: DVec3,
    /// Torque on the second sphere.
    pub torque_j: DVec3,
}

/// Evaluates the contacts `act[k]` (first, second slot; the caller has checked
/// `0 < |x_s − x_t|² < (r_s + r_t)²`, sphere_sphere's condition) with tangential histories
/// `act[k].hist`, writing the updated history to `shear[act[k].h]` and the force to `out[k]`.
/// Returns the largest `overlap / min(r_s, r_t)`.
///
/// Always inlined, so that it is compiled for the instruction set of the caller's SIMD
/// dispatch (`contacts::ChunkPass`).
#[inline(always)]
pub(crate) fn pair_batch(
    s: &SphereData<'_>,
    pc: &[PairConst],
    dt: f64,
    act: &[Active],
    shear: &mut [DVec3],
    out: &mut [PairOut],
) -> f64 {
    // One material: every contact has the same coefficients, broadcast instead of gathered
    // per lane through the rows' material indices (same values, so the same results).
    if s.n_mat == 1 && s.coef.len() == 1 {
        batch::<true>(s, pc, dt, act, shear, out)
    } else {
        batch::<false>(s, pc, dt, act, shear, out)
    }
}

/// [`pair_batch`] with the coefficients `s.coef[0]` for every contact (`UNIFORM`) or gathered
/// per lane.
#[inline(always)]
fn batch<const UNIFORM: bool>(
    s: &SphereData<'_>,
    pc: &[PairConst],
    dt: f64,
    act: &[Active],
    shear: &mut [DVec3],
    out: &mut [PairOut],
) -> f64 {
    let count = act.len();
    debug_assert!(out.len() >= count);
    let mut max_ratio = F::splat(0.0);
    let mut k0 = 0;
    while k0 < count {
        // Lanes past the end repeat the last contact; their results are discarded.
        let idx: [usize; LANES] = from_fn(|l| (k0 + l).min(count - 1));
        let e: [Active; LANES] = idx.map(|k| act[k]);
        let ia: [usize; LANES] = e.map(|e| e.s as usize);
        let ib: [usize; LANES] = e.map(|e| e.t as usize);
        let hk: [usize; LANES] = e.map(|e| e.h as usize);
        let coefs: [&PairCoefficients; LANES] = if UNIFORM {
            [&s.coef[0]; LANES]
        } else {
            from_fn(|l| &s.coef[s.rows[ia[l]].mat as usize * s.n_mat + s.rows[ib[l]].mat as usize])
        };
        let cf = |f: fn(&PairCoefficients) -> f64| {
            if UNIFORM {
                F::splat(f(coefs[0]))
            } else {
                F(from_fn(|l| f(coefs[l])))
            }
        };
        let ri: [&Row; LANES] = ia.map(|k| &s.rows[k]);
        let rj: [&Row; LANES] = ib.map(|k| &s.rows[k]);
        // Inputs are gathered where they are first used (shorter live ranges, fewer spills of
        // the 16 xmm registers); the operations and their order are those of the scalar law.

        // ContactKinematics::sphere_sphere.
        let r_i = F(ri.map(|q| q.r));
        let r_j = F(rj.map(|q| q.r));
        let d = V::from_vecs(&ri.map(|q| q.x)).sub(V::from_vecs(&rj.map(|q| q.x)));
        let rsum = r_i + r_j;
        let dist2 = d.dot(d);
        let dist = dist2.sqrt();
        let overlap = rsum - dist;
        let n = d.scale(F::splat(1.0) / dist);
        let consts: [&PairConst; LANES] = hk.map(|h| &pc[h]);
        let r_eff = F(consts.map(|c| c.r_eff));
        let half = F::splat(0.5);
        let lever_i = r_i - half * overlap;
        let lever_j = r_j - half * overlap;

        // contact_force.
        let zero = F::splat(0.0);
        let delta = overlap;
        let sqrtval = (r_eff * delta).sqrt();
        let sn = F::splat(2.0) * cf(|c| c.e_star) * sqrtval;
        let st = F::splat(8.0) * cf(|c| c.g_star) * sqrtval;
        let kn = F::splat(2.0 / 3.0) * sn;
        let kt = st;
        // contact_force uses γ = 0 for β = 0; here c = −2√(5/6)·0 = −0 gives γ = −0, which
        // changes at most the sign of a zero result (F_n = k_n δ − γ v_n with k_n δ > 0).
        let c = F::splat(-2.0 * SQRT_FIVE_SIXTHS) * cf(|c| c.beta);
        let gamman = c * (sn * F(consts.map(|c| c.m_eff))).sqrt();
        let gammat = gamman * cf(|c| c.tangential_damping_factor());
        let v_rel = V::from_vecs(&ri.map(|q| q.v)).sub(V::from_vecs(&rj.map(|q| q.v)));
        let vn = v_rel.dot(n);
        let fn_elastic = kn * delta;
        let fn_total = fn_elastic - gamman * vn;
        let vt = v_rel.sub(n.scale(vn));
        let w_i = V::from_vecs(&ri.map(|q| q.w));
        let w_j = V::from_vecs(&rj.map(|q| q.w));
        let wr = w_i.sub(w_j);
        let vtr = vt.sub(w_i.scale(lever_i).add(w_j.scale(lever_j)).cross(n));
        let hist = V::from_vecs(&e.map(|e| e.hist));
        let mut sh = hist.add(vtr.scale(F::splat(dt)));
        sh = sh.sub(n.scale(sh.dot(n)));
        let ft0 = sh.scale(-kt);
        let ft_friction = cf(|c| c.friction) * fn_total.abs();
        let shr2 = sh.dot(sh);
        // Sliding implies |shear|² > 0 (k_t²|s|² > (μF_n)² ≥ 0), so contact_force's
        // `shr2 == 0` sub-case never applies to a sliding lane.
        let sliding = (kt * kt * shr2).gt(ft_friction * ft_friction);
        let ft_damped = ft0.sub(vtr.scale(gammat));
        let (ft, sh) = if sliding.any() {
            let ratio = ft_friction / (kt * shr2.sqrt());
            (
                V::select(sliding, ft0.scale(ratio), ft_damped),
                V::select(sliding, sh.scale(ratio), sh),
            )
        } else {
            (ft_damped, sh)
        };
        let tor = n.cross(ft);
        let mut torque_i = tor.scale(-lever_i);
        let mut torque_j = tor.scale(-lever_j);
        let wr2 = wr.dot(wr);
        let rolling = cf(|c| c.rolling_friction);
        let rolls = rolling.gt(zero).and(wr2.gt(zero));
        if rolls.any() {
            let mut mr = wr.scale(rolling * fn_elastic * r_eff / wr2.sqrt());
            mr = mr.sub(n.scale(mr.dot(n)));
            if rolls.all() {
                torque_i = torque_i.sub(mr);
                torque_j = torque_j.add(mr);
            } else {
                torque_i = V::select(rolls, torque_i.sub(mr), torque_i);
                torque_j = V::select(rolls, torque_j.add(mr), torque_j);
            }
        }
        let mut force = n.scale(fn_total).add(ft);
        let mut ratio = delta * F(consts.map(|c| c.inv_r_min));

        // δ ≤ 0 (possible only through rounding): contact_force's zero force, cleared history.
        let valid = overlap.gt(zero); // false for δ ≤ 0 and NaN
        let mut sh = sh;
        if !valid.all() {
            force = V::select(valid, force, V::zero());
            torque_i = V::select(valid, torque_i, V::zero());
            torque_j = V::select(valid, torque_j, V::zero());
            sh = V::select(valid, sh, V::zero());
            ratio = F::select(valid, ratio, zero);
        }

        let lanes = (count - k0).min(LANES);
        for l in 0..lanes {
            shear[hk[l]] = sh.lane(l);
            out[k0 + l] = PairOut {
                force: force.lane(l),
                torque_i: torque_i.lane(l),
                torque_j: torque_j.lane(l),
            };
            max_ratio.0[l] = max_ratio.0[l].max(ratio.0[l]);
        }
        k0 += LANES;
    }
    max_ratio.0.iter().copied().fold(0.0, f64::max)
}

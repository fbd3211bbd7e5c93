//! Exact half kicks under an implicit linear drag (the module docs of [`crate::system`],
//! "External loads"): `m dv/dt = F − C v` with `F` held over `h`, solved in closed form so a
//! drag of any strength is stable. `C` is a scalar (isotropic) or a symmetric positive
//! semi-definite 3×3 tensor (an isotropic part plus the `n nᵀ` terms of a normal lubrication
//! resistance), whose exponential is taken through its eigen-decomposition.

use glam::{DMat3, DVec3};

/// The exact half kick under a linear drag `c` for mass (or inertia) `m` over `h`: `(e, φ)`
/// with `v(h) = e v(0) + φ F` for `m dv/dt = F − c v`, `F` constant; `(1, h/m)` for `c = 0`.
pub(crate) fn drag_half_kick(c: f64, m: f64, h: f64) -> (f64, f64) {
    if c == 0.0 {
        return (1.0, h / m);
    }
    let x = c * h / m;
    ((-x).exp(), -(-x).exp_m1() / c)
}

/// The exact half kick under the tensor drag `c I + K` (`K` symmetric, positive
/// semi-definite): `(E, Φ)` with `v(h) = E v(0) + Φ F`, `E = exp(−(cI + K) h/m)`,
/// `Φ = (cI + K)⁻¹ (I − E)` (the limit `h/m` on null directions). With `K = 0` it is the
/// scalar kick of [`drag_half_kick`] on the diagonal.
pub(crate) fn tensor_half_kick(c: f64, k: DMat3, m: f64, h: f64) -> (DMat3, DMat3) {
    let (lambda, q) = symmetric_eigen(k);
    let mut e = DMat3::ZERO;
    let mut phi = DMat3::ZERO;
    for (i, l) in lambda.iter().enumerate() {
        let qi = q.col(i);
        let outer = DMat3::from_cols(qi * qi.x, qi * qi.y, qi * qi.z);
        let (ei, pi) = drag_half_kick(c + l.max(0.0), m, h);
        e += outer * ei;
        phi += outer * pi;
    }
    (e, phi)
}

/// Eigenvalues and orthonormal eigenvectors (columns) of a symmetric 3×3 matrix by cyclic
/// Jacobi rotations (Golub & Van Loan §8.5), converged to round-off. (Index loops: the
/// rotations address rows and columns by number.)
#[allow(clippy::needless_range_loop)]
pub(crate) fn symmetric_eigen(a: DMat3) -> ([f64; 3], DMat3) {
    let mut m = [
        [a.x_axis.x, a.y_axis.x, a.z_axis.x],
        [a.x_axis.y, a.y_axis.y, a.z_axis.y],
        [a.x_axis.z, a.y_axis.z, a.z_axis.z],
    ];
    // Symmetrise (the caller's tensor is symmetric up to round-off).
    for i in 0..3 {
        for j in 0..i {
            let s = 0.5 * (m[i][j] + m[j][i]);
            m[i][j] = s;
            m[j][i] = s;
        }
    }
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let scale = m.iter().flatten().fold(0.0f64, |s, x| s.max(x.abs()));
    if scale > 0.0 {
        for _sweep in 0..32 {
            let off = m[0][1].abs() + m[0][2].abs() + m[1][2].abs();
            if off <= 1e-15 * scale {
                break;
            }
            for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
                if m[p][q] == 0.0 {
                    continue;
                }
                let theta = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for r in 0..3 {
                    let (mrp, mrq) = (m[r][p], m[r][q]);
                    m[r][p] = c * mrp - s * mrq;
                    m[r][q] = s * mrp + c * mrq;
                }
                for r in 0..3 {
                    let (mpr, mqr) = (m[p][r], m[q][r]);
                    m[p][r] = c * mpr - s * mqr;
                    m[q][r] = s * mpr + c * mqr;
                }
                for row in &mut v {
                    let (vp, vq) = (row[p], row[q]);
                    row[p] = c * vp - s * vq;
                    row[q] = s * vp + c * vq;
                }
            }
        }
    }
    let col = |j: usize| DVec3::new(v[0][j], v[1][j], v[2][j]);
    (
        [m[0][0], m[1][1], m[2][2]],
        DMat3::from_cols(col(0), col(1), col(2)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_reconstructs_a_lubrication_tensor() {
        let n1 = DVec3::new(1.0, 2.0, -0.5).normalize();
        let n2 = DVec3::new(-0.3, 0.1, 1.0).normalize();
        let outer = |n: DVec3, c: f64| DMat3::from_cols(n * n.x, n * n.y, n * n.z) * c;
        let k = outer(n1, 7.0) + outer(n2, 0.25);
        let (l, q) = symmetric_eigen(k);
        let back = q * DMat3::from_diagonal(DVec3::from(l)) * q.transpose();
        let err = (0..3)
            .map(|i| (back.col(i) - k.col(i)).length())
            .fold(0.0, f64::max);
        assert!(err < 1e-13, "reconstruction error {err:e}, tolerance 1e-13");
        let orth = (q.transpose() * q - DMat3::IDENTITY).abs_diff_eq(DMat3::ZERO, 1e-14);
        assert!(orth, "eigenvectors not orthonormal: {q:?}");
    }

    #[test]
    fn tensor_kick_is_the_exact_solution_along_and_across_the_normal() {
        let n = DVec3::new(0.0, 0.6, 0.8);
        let (c, kn, m, h) = (2.0, 50.0, 3.0, 0.1);
        let k = DMat3::from_cols(n * n.x, n * n.y, n * n.z) * kn;
        let (e, phi) = tensor_half_kick(c, k, m, h);
        let t = DVec3::X;
        let (v0, f) = (n * 1.5 + t * -0.7, n * 4.0 + t * 2.0);
        let v = e * v0 + phi * f;
        // Each direction decays on its own: v(h) = e^{−λh/m} v0 + (1 − e^{−λh/m}) F/λ.
        let exact = |lam: f64, v0: f64, f: f64| {
            let x = (-lam * h / m).exp();
            x * v0 + (1.0 - x) * f / lam
        };
        let (vn, vt) = (exact(c + kn, 1.5, 4.0), exact(c, -0.7, 2.0));
        assert!(
            (v.dot(n) - vn).abs() < 1e-13 && (v.dot(t) - vt).abs() < 1e-13,
            "normal: exact {vn}, kick {}; tangential: exact {vt}, kick {}; tolerance 1e-13",
            v.dot(n),
            v.dot(t)
        );
    }
}

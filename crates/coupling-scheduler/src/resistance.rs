//! Closed-form resistances of a sphere near a plane wall (REFERENCES.md D5, C6), used by the
//! large-interval scheme's wall-corrected self-resistance and by the validation cases.

/// Brenner's (1961) exact drag factor `F / (6πμaU)` for a sphere approaching a plane wall
/// along its normal, `h_over_a` = centre-to-wall distance over radius (> 1):
/// `(4/3) sinh α Σ_{n≥1} n(n+1)/((2n−1)(2n+3)) [(2 sinh((2n+1)α) + (2n+1) sinh 2α) /
/// (4 sinh²((n+½)α) − (2n+1)² sinh² α) − 1]`, `cosh α = h/a` (REFERENCES.md D5). Returns 1 for
/// `h/a = ∞` and `+∞` at contact.
pub fn brenner_normal_factor(h_over_a: f64) -> f64 {
    if h_over_a.is_nan() {
        return f64::NAN;
    }
    if h_over_a <= 1.0 {
        return f64::INFINITY;
    }
    if h_over_a > 1e6 {
        return 1.0;
    }
    let alpha = h_over_a.acosh();
    let (sa, s2a) = (alpha.sinh(), (2.0 * alpha).sinh());
    let mut sum = 0.0;
    for n in 1..200_000u64 {
        let nf = n as f64;
        let k = 2.0 * nf + 1.0;
        if k * alpha > 600.0 {
            break;
        }
        let num = 2.0 * (k * alpha).sinh() + k * s2a;
        let sh = ((nf + 0.5) * alpha).sinh();
        let den = 4.0 * sh * sh - k * k * sa * sa;
        let term = nf * (nf + 1.0) / ((2.0 * nf - 1.0) * (2.0 * nf + 3.0)) * ((num - den) / den);
        sum += term;
        if term.abs() < 1e-16 * sum.abs() {
            break;
        }
    }
    4.0 / 3.0 * sa * sum
}

/// Faxén's drag factor for a sphere translating parallel to one plane wall, `λ = a/h`
/// (REFERENCES.md C6): `1/(1 − (9/16)λ + (1/8)λ³ − (45/256)λ⁴ − (1/16)λ⁵)`.
pub fn faxen_parallel_factor(lambda: f64) -> f64 {
    1.0 / (1.0 - 9.0 / 16.0 * lambda + lambda.powi(3) / 8.0
        - 45.0 / 256.0 * lambda.powi(4)
        - lambda.powi(5) / 16.0)
}

/// Cox & Brenner's (1967) small-gap asymptote of the normal factor, `a/δ + (1/5) ln(a/δ) +
/// 0.971`, `δ` the gap (REFERENCES.md D5).
pub fn cox_brenner_small_gap(gap_over_a: f64) -> f64 {
    1.0 / gap_over_a + 0.2 * (1.0 / gap_over_a).ln() + 0.971
}

#[cfg(test)]
mod tests {
    use super::*;

    /// REFERENCES.md D5 values of Brenner's series.
    #[test]
    fn brenner_series_matches_the_tabulated_values() {
        let table = [
            (1.05, 21.586),
            (1.1, 11.459),
            (1.2, 6.341),
            (1.5, 3.205),
            (2.0, 2.126),
            (3.7622, 1.4129),
            (10.068, 1.1252),
        ];
        for (h, f) in table {
            let m = brenner_normal_factor(h);
            assert!(
                (m - f).abs() < 1.5e-3 * f,
                "h/a = {h}: reference {f}, measured {m}, tolerance 0.15 %"
            );
        }
        // Small-gap limit (Cox & Brenner): within 1 % at gap/a = 0.01.
        let (m, a) = (brenner_normal_factor(1.01), cox_brenner_small_gap(0.01));
        assert!(
            (m - a).abs() < 0.01 * a,
            "gap 0.01 a: asymptote {a}, series {m}, tolerance 1 %"
        );
    }
}

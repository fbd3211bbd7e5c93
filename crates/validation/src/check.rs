//! The validation record: a [`Check`] compares a measured value with its reference under a
//! [`Tolerance`]; [`assert_checks`] asserts a list of them in a test.

use serde::Serialize;

/// How a measured value is compared with its reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Tolerance {
    /// `|measured − reference| / |reference| ≤ tol`.
    Relative(f64),
    /// `|measured − reference| ≤ tol`.
    Absolute(f64),
    /// `measured ≥ reference` (a lower bound, e.g. an observed order of accuracy); tolerance 0.
    AtLeast,
    /// `measured ≤ reference` (an upper bound, e.g. a residual).
    AtMost,
}

/// One validated quantity: a reference value (closed form or published table), the measured
/// value and the tolerance.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// Case name, e.g. `"B2 cantilever tip load"` (REFERENCES.md numbering first).
    pub case: String,
    /// Quantity and unit, e.g. `"tip deflection (m)"`.
    pub quantity: String,
    /// Reference value.
    pub reference: f64,
    /// Measured value.
    pub measured: f64,
    /// Comparison rule.
    pub tolerance: Tolerance,
}

impl Check {
    /// A check from its parts.
    pub fn new(
        case: impl Into<String>,
        quantity: impl Into<String>,
        reference: f64,
        measured: f64,
        tolerance: Tolerance,
    ) -> Self {
        Self {
            case: case.into(),
            quantity: quantity.into(),
            reference,
            measured,
            tolerance,
        }
    }

    /// The error in the tolerance's own measure (relative, absolute, or signed margin for
    /// bounds). NaN measured values give NaN.
    pub fn error(&self) -> f64 {
        match self.tolerance {
            Tolerance::Relative(_) => (self.measured - self.reference).abs() / self.reference.abs(),
            Tolerance::Absolute(_) => (self.measured - self.reference).abs(),
            Tolerance::AtLeast => self.reference - self.measured,
            Tolerance::AtMost => self.measured - self.reference,
        }
    }

    /// The tolerance value (0 for bounds).
    pub fn tolerance_value(&self) -> f64 {
        match self.tolerance {
            Tolerance::Relative(t) | Tolerance::Absolute(t) => t,
            Tolerance::AtLeast | Tolerance::AtMost => 0.0,
        }
    }

    /// True when the measured value is finite and within tolerance.
    pub fn pass(&self) -> bool {
        let e = self.error();
        self.measured.is_finite() && e.is_finite() && e <= self.tolerance_value()
    }

    /// A one-line human-readable description with reference, measured, error and tolerance.
    pub fn describe(&self) -> String {
        let rule = match self.tolerance {
            Tolerance::Relative(t) => {
                format!("relative error {:.3e} (tolerance {t:.3e})", self.error())
            }
            Tolerance::Absolute(t) => {
                format!("absolute error {:.3e} (tolerance {t:.3e})", self.error())
            }
            Tolerance::AtLeast => "must be ≥ reference".to_string(),
            Tolerance::AtMost => "must be ≤ reference".to_string(),
        };
        format!(
            "{} — {}: reference {:.6e}, measured {:.6e}, {} → {}",
            self.case,
            self.quantity,
            self.reference,
            self.measured,
            rule,
            if self.pass() { "pass" } else { "FAIL" }
        )
    }

    /// The row as written to `report.json`: keys `case, quantity, reference, measured, error,
    /// tolerance, pass`.
    pub fn to_row(&self) -> Row {
        Row {
            case: self.case.clone(),
            quantity: self.quantity.clone(),
            reference: self.reference,
            measured: self.measured,
            error: self.error(),
            tolerance: self.tolerance_value(),
            pass: self.pass(),
        }
    }
}

/// A serialisable report row (exactly the keys of `target/validation/report.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// Case name.
    pub case: String,
    /// Quantity and unit.
    pub quantity: String,
    /// Reference value.
    pub reference: f64,
    /// Measured value.
    pub measured: f64,
    /// Error in the tolerance's measure.
    pub error: f64,
    /// Tolerance.
    pub tolerance: f64,
    /// Within tolerance.
    pub pass: bool,
}

/// Panics with every failing check described (reference, measured, error, tolerance); prints
/// all checks so a passing test log still shows the measured values.
pub fn assert_checks(checks: &[Check]) {
    assert!(!checks.is_empty(), "a validation case produced no checks");
    let mut failed = Vec::new();
    for c in checks {
        println!("{}", c.describe());
        if !c.pass() {
            failed.push(c.describe());
        }
    }
    assert!(
        failed.is_empty(),
        "validation failed:\n{}",
        failed.join("\n")
    );
}

//! OpenFOAM's side of the comparison: the ascii `volVectorField` and the icoFoam log.

use std::path::Path;

use glam::DVec3;

use super::common::BenchError;

/// Parses the `internalField` of an OpenFOAM ascii `volVectorField` (`nonuniform
/// List<vector> N ( (x y z) … )` or `uniform (x y z)`, the latter expanded to `cells`
/// entries); `origin` names the source in errors.
pub fn parse_foam_vector_field(
    text: &str,
    cells: usize,
    origin: &str,
) -> Result<Vec<DVec3>, BenchError> {
    let err = |reason: String| BenchError::FoamFile {
        path: origin.to_string(),
        reason,
    };
    let start = text
        .find("internalField")
        .ok_or_else(|| err("no `internalField` entry".into()))?;
    let rest = &text[start + "internalField".len()..];
    let rest = rest.trim_start();
    let num = |s: &str| -> Result<f64, BenchError> {
        s.parse::<f64>()
            .map_err(|_| err(format!("`{s}` is not a number")))
    };
    let vec3 = |s: &str| -> Result<DVec3, BenchError> {
        let parts: Vec<&str> = s.split_whitespace().collect();
        if parts.len() != 3 {
            return Err(err(format!("`({s})` is not a 3-vector")));
        }
        Ok(DVec3::new(num(parts[0])?, num(parts[1])?, num(parts[2])?))
    };
    if let Some(r) = rest.strip_prefix("uniform") {
        let (a, b) = (r.find('('), r.find(')'));
        let (Some(a), Some(b)) = (a, b) else {
            return Err(err("malformed `uniform` value".into()));
        };
        let v = vec3(&r[a + 1..b])?;
        return Ok(vec![v; cells]);
    }
    let r = rest
        .strip_prefix("nonuniform")
        .ok_or_else(|| err("internalField is neither `uniform` nor `nonuniform`".into()))?
        .trim_start();
    let r = r
        .strip_prefix("List<vector>")
        .ok_or_else(|| err("expected `List<vector>` (is this a vector field?)".into()))?
        .trim_start();
    let open = r
        .find('(')
        .ok_or_else(|| err("no opening `(` of the list".into()))?;
    let count: usize = r[..open].trim().parse().map_err(|_| {
        err(format!(
            "list size `{}` is not an integer",
            r[..open].trim()
        ))
    })?;
    if count != cells {
        return Err(err(format!(
            "list has {count} entries, the grid has {cells} cells"
        )));
    }
    let mut out = Vec::with_capacity(count);
    let mut body = &r[open + 1..];
    while out.len() < count {
        let a = body
            .find('(')
            .ok_or_else(|| err(format!("list ends after {} of {count} vectors", out.len())))?;
        let b = body[a..]
            .find(')')
            .ok_or_else(|| err(format!("unterminated vector {}", out.len())))?
            + a;
        out.push(vec3(&body[a + 1..b])?);
        body = &body[b + 1..];
    }
    if let Some(v) = out.iter().find(|v| !v.is_finite()) {
        return Err(err(format!("non-finite vector {v:?}")));
    }
    Ok(out)
}

/// Reads an OpenFOAM ascii `volVectorField` file (e.g. icoFoam's `0.1/U`) with `cells`
/// cells; see [`parse_foam_vector_field`].
pub fn read_foam_vector_field(path: &Path, cells: usize) -> Result<Vec<DVec3>, BenchError> {
    let text = std::fs::read_to_string(path).map_err(|e| BenchError::FoamFile {
        path: path.display().to_string(),
        reason: e.to_string(),
    })?;
    parse_foam_vector_field(&text, cells, &path.display().to_string())
}

/// Figures parsed from an icoFoam log (`log.icoFoam` of the anchor run).
#[derive(Debug, Clone, PartialEq)]
pub struct IcoFoamLog {
    /// Time steps (`Time = …` lines).
    pub steps: usize,
    /// Last `ExecutionTime` (s): OpenFOAM's `elapsedCpuTime`, the process CPU time, little
    /// affected by other load on the machine.
    pub cpu_seconds: f64,
    /// Last `ClockTime` (s, whole seconds): wall time.
    pub clock_seconds: f64,
    /// Mean PCG iterations per step, summed over the PISO correctors.
    pub pressure_iterations: f64,
    /// Mean smoothSolver iterations per step, summed over Ux, Uy, Uz.
    pub velocity_iterations: f64,
    /// Last "time step continuity errors : sum local" (`Δt ⟨|∇·φ|⟩_V`).
    pub continuity_error: f64,
}

/// Parses an icoFoam log; `origin` names the source in errors.
pub fn parse_icofoam_log(text: &str, origin: &str) -> Result<IcoFoamLog, BenchError> {
    let err = |reason: String| BenchError::FoamFile {
        path: origin.to_string(),
        reason,
    };
    let after = |line: &str, key: &str| -> Option<f64> {
        let rest = &line[line.find(key)? + key.len()..];
        rest.trim_start()
            .split(|c: char| c.is_whitespace() || c == ',')
            .next()?
            .parse()
            .ok()
    };
    let mut log = IcoFoamLog {
        steps: 0,
        cpu_seconds: f64::NAN,
        clock_seconds: f64::NAN,
        pressure_iterations: 0.0,
        velocity_iterations: 0.0,
        continuity_error: f64::NAN,
    };
    for line in text.lines() {
        if line.starts_with("Time = ") {
            log.steps += 1;
        } else if line.starts_with("ExecutionTime") {
            log.cpu_seconds = after(line, "ExecutionTime =").unwrap_or(f64::NAN);
            log.clock_seconds = after(line, "ClockTime =").unwrap_or(f64::NAN);
        } else if line.contains("Solving for p,") {
            log.pressure_iterations += after(line, "No Iterations").unwrap_or(f64::NAN);
        } else if line.contains("Solving for U") {
            log.velocity_iterations += after(line, "No Iterations").unwrap_or(f64::NAN);
        } else if line.contains("continuity errors") {
            log.continuity_error = after(line, "sum local =").unwrap_or(f64::NAN);
        }
    }
    if log.steps == 0 || !log.cpu_seconds.is_finite() {
        return Err(err(
            "no `Time =` steps with an `ExecutionTime` (not an icoFoam log?)".into(),
        ));
    }
    log.pressure_iterations /= log.steps as f64;
    log.velocity_iterations /= log.steps as f64;
    Ok(log)
}

/// Reads an icoFoam log file; see [`parse_icofoam_log`].
pub fn read_icofoam_log(path: &Path) -> Result<IcoFoamLog, BenchError> {
    let text = std::fs::read_to_string(path).map_err(|e| BenchError::FoamFile {
        path: path.display().to_string(),
        reason: e.to_string(),
    })?;
    parse_icofoam_log(&text, &path.display().to_string())
}

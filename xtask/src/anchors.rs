//! Peer-code anchors for `cargo xtask bench`: LIGGGHTS 3.8 and OpenFOAM (icoFoam) run on the
//! decks in `../shared/anchors/` when they are installed. Never needed by `cargo test`.

use std::path::{Path, PathBuf};
use std::process::Command;

pub mod pore_foam;

/// The anchor decks folder (`<project>/../shared/anchors`), if present.
pub fn anchors_dir(root: &Path) -> Option<PathBuf> {
    let d = root.join("..").join("shared").join("anchors");
    d.is_dir().then_some(d)
}

/// True when `prog` is on PATH.
pub fn on_path(prog: &str) -> bool {
    Command::new("sh")
        .arg("-c")
        .arg(format!("command -v {prog}"))
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

/// LIGGGHTS timing of the settled phase of the anchor deck.
#[derive(Debug, Clone, Copy)]
pub struct LiggghtsTiming {
    /// Spheres in the deck.
    pub spheres: usize,
    /// Steps timed (the settled phase).
    pub steps: u64,
    /// CPU seconds LIGGGHTS reported for those steps.
    pub seconds: f64,
}

impl LiggghtsTiming {
    /// Sphere-steps per second.
    pub fn rate(&self) -> f64 {
        self.spheres as f64 * self.steps as f64 / self.seconds
    }
}

/// Parses the thermo table (`step atoms ke cpu`) of the second `run` of the settle deck and
/// returns the CPU time between steps `from` and `to`.
pub fn parse_liggghts_cpu(log: &str, from: u64, to: u64) -> Option<f64> {
    let mut rows: Vec<(u64, f64)> = Vec::new();
    for line in log.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() == 4
            && let (Ok(step), Ok(cpu)) = (f[0].parse::<u64>(), f[3].parse::<f64>())
        {
            rows.push((step, cpu));
        }
    }
    // the second run starts again at cpu 0: keep rows after the last reset
    let start = rows.iter().rposition(|&(_, c)| c == 0.0).unwrap_or(0);
    let rows = &rows[start..];
    let at = |s: u64| rows.iter().find(|r| r.0 == s).map(|r| r.1);
    Some(at(to)? - at(from)?)
}

/// Runs LIGGGHTS on the settle deck (N spheres, 20000 steps, thermo every 1000 steps) and
/// times the settled phase, steps 15000–20000, as the deck's header prescribes.
pub fn run_liggghts(root: &Path, spheres: usize) -> anyhow::Result<LiggghtsTiming> {
    let deck = anchors_dir(root)
        .map(|d| d.join("liggghts").join("settle.in"))
        .filter(|p| p.is_file())
        .ok_or_else(|| anyhow::anyhow!("../shared/anchors/liggghts/settle.in not found"))?;
    let work = std::env::temp_dir().join(format!("rodflow-liggghts-{}", std::process::id()));
    std::fs::create_dir_all(&work)?;
    let text = std::fs::read_to_string(&deck)?.replace("thermo 5000", "thermo 1000");
    std::fs::write(work.join("settle.in"), text)?;
    let out = Command::new("liggghts")
        .current_dir(&work)
        .args([
            "-in",
            "settle.in",
            "-var",
            "N",
            &spheres.to_string(),
            "-var",
            "STEPS",
            "20000",
            "-log",
            "none",
        ])
        .output()?;
    let log = String::from_utf8_lossy(&out.stdout);
    std::fs::write(work.join("log.liggghts"), log.as_bytes())?;
    anyhow::ensure!(
        out.status.success(),
        "liggghts failed; log in {}",
        work.display()
    );
    let seconds = parse_liggghts_cpu(&log, 15000, 20000)
        .ok_or_else(|| anyhow::anyhow!("no thermo rows 15000/20000 in {}", work.display()))?;
    Ok(LiggghtsTiming {
        spheres,
        steps: 5000,
        seconds,
    })
}

/// Runs icoFoam on the cavity3d anchor (64³, 100 steps) in a temporary copy of the case, as
/// the deck's `run.sh` does, but with `writeInterval 100` so the final field `0.1/U` is written
/// for the profile comparison (the deck as shipped writes nothing: its interval is 1000 steps).
/// Returns the wall time of the icoFoam process and the case directory.
pub fn run_icofoam(root: &Path) -> anyhow::Result<(f64, PathBuf)> {
    let case = anchors_dir(root)
        .map(|d| d.join("openfoam").join("cavity3d"))
        .filter(|p| p.join("system").join("controlDict").is_file())
        .ok_or_else(|| anyhow::anyhow!("../shared/anchors/openfoam/cavity3d not found"))?;
    let work = std::env::temp_dir().join(format!("rodflow-icofoam-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&work);
    for sub in ["0", "constant", "system"] {
        copy_dir(&case.join(sub), &work.join(sub))?;
    }
    let cd = work.join("system").join("controlDict");
    let text = std::fs::read_to_string(&cd)?;
    let text: String = text
        .lines()
        .map(|l| {
            if l.trim_start().starts_with("writeInterval") {
                "writeInterval 100;"
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&cd, text)?;
    let script = "set +u; source /usr/share/openfoam/etc/bashrc >/dev/null 2>&1; set -e; \
                  blockMesh > log.blockMesh 2>&1; \
                  s=$(date +%s.%N); icoFoam > log.icoFoam 2>&1; e=$(date +%s.%N); \
                  echo \"wall_s=$(awk \"BEGIN{print $e - $s}\")\"";
    let out = Command::new("bash")
        .arg("-c")
        .arg(script)
        .current_dir(&work)
        .output()?;
    let log = String::from_utf8_lossy(&out.stdout);
    anyhow::ensure!(
        out.status.success(),
        "icoFoam run failed in {}:\n{log}",
        work.display()
    );
    let wall = log
        .lines()
        .find_map(|l| l.strip_prefix("wall_s="))
        .and_then(|s| s.trim().parse::<f64>().ok())
        .ok_or_else(|| {
            anyhow::anyhow!("no wall time from the icoFoam run in {}", work.display())
        })?;
    Ok((wall, work))
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let target = to.join(e.file_name());
        if e.file_type()?.is_dir() {
            copy_dir(&e.path(), &target)?;
        } else {
            std::fs::copy(e.path(), &target)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_second_run_cpu_column() {
        let log = "    Step    Atoms         KinEng            CPU \n       1     8000    0.03    0.011 \n       1     8000    0.03              0 \n   15000     8000  0.0008    10.216964 \n   20000     8000  4.6e-05    17.259177 \n";
        let s = parse_liggghts_cpu(log, 15000, 20000).expect("rows present");
        assert!(
            (s - 7.042213).abs() < 1e-9,
            "cpu difference: expected 7.042213, got {s}"
        );
    }
}

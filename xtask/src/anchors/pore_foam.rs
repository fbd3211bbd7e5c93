//! icoFoam on the pore channel of issue #13 ([`PoreConfig`]): a generated case of the same
//! channel, cells of the same size on average, the same Δt and number of steps, static walls.
//!
//! Mesh. `blockMesh` with five hexahedral blocks along x — inlet straight, converging ramp,
//! throat, diverging ramp, outlet straight — whose y sides follow the constriction's walls
//! (sloped in the ramps). Blocks that share a face must share its cells, so every block has
//! the same number of cells across y: `ny` is chosen so that the mesh has as many cells as
//! the fluid region holds cells of rodflow's size h (fluid area of the x–y section / (L h)),
//! i.e. the *mean* y spacing is h; it is coarser than h in the straight parts and finer in
//! the throat. x and z spacings are h in every block.
//!
//! Tolerances. rodflow's pressure solve ([`fluid_ib::SolverOptions::pressure_tolerance`],
//! 1e-8) stops at `‖b − Aδp‖₂ ≤ tol ‖b‖₂` for the pressure *increment* started from zero,
//! so `‖b‖₂` is the solve's initial residual: it asks for a reduction of the residual by
//! `tol`. icoFoam solves for the full pressure started from the last one, whose initial
//! residual plays the part of rodflow's `‖b‖`; the same request is `relTol tol` with
//! `tolerance 0` (OpenFOAM's `tolerance` bounds the normalised residual, an absolute
//! measure). Both PISO correctors (`p` and `pFinal`) get it: rodflow's single projection is
//! solved to that tolerance, and a looser first corrector (the cavity anchor's `relTol 0.05`)
//! would make icoFoam's step cheaper than rodflow's for a reason other than speed. The
//! momentum solves ([`fluid_ib::SolverOptions::velocity_tolerance`], 1e-8) are relative to
//! the full right-hand side, not to an increment; OpenFOAM's normalised residual divides by
//! `Σ|b − A x̄| + Σ|A x − A x̄|`, the size of the full system too, so they map to
//! `tolerance 1e-8`, `relTol 0`. The momentum solver is PBiCGStab + DILU (at ν Δt / h² ≈ 200
//! the momentum matrix is a stiff Helmholtz operator on which the cavity's Gauss–Seidel
//! smoother crawls); the pressure solver is PCG + DIC (the cavity anchor's) or GAMG.
//!
//! Stability. With the cavity anchor's PISO settings (2 correctors, no non-orthogonal
//! corrector) icoFoam diverges on this mesh at rodflow's Δt (max Courant 0, 1.3, 6.9, 413 in
//! the first four steps), and at every Δt tried down to 1/200 of it. Two causes: the ramps'
//! cells are sheared by up to 44° (checkMesh), and without non-orthogonal correctors the
//! lagged explicit part of the pressure Laplacian grows; and at rodflow's ν Δt / h² ≈ 200
//! (≈ 1000 on the throat's finer y spacing) 2 PISO correctors do not converge the
//! pressure–velocity coupling (a straight duct of the same section diverges at ν Δt / h² = 22
//! with 2 correctors and is stable with 10). With 2 non-orthogonal correctors the pore mesh
//! is stable at ν Δt / Δy² = 1 on the finest y spacing and still diverges at 11.
//! [`IcoSettings`] therefore carries both counts; the bench runs the requested settings for
//! a few steps (to show the divergence and their cost per step) and stable runs at the
//! smaller Δt for the timing and the flow-rate cross-check.
//!
//! Never needed by `cargo test`: only [`run_pore_icofoam`] calls OpenFOAM.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use bench_cases::fluid::{PoreConfig, parse_icofoam_log};

/// OpenFOAM's environment script (Debian's `openfoam` package).
pub const FOAM_BASHRC: &str = "/usr/share/openfoam/etc/bashrc";

/// True when OpenFOAM can be run: `icoFoam` on PATH or Debian's environment script present.
pub fn openfoam_installed() -> bool {
    super::on_path("icoFoam") || Path::new(FOAM_BASHRC).is_file()
}

/// icoFoam's pressure solver in the generated `fvSolution`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PressureSolver {
    /// Conjugate gradients with the diagonal incomplete Cholesky preconditioner (as in the
    /// cavity anchor).
    PcgDic,
    /// OpenFOAM's algebraic multigrid with Gauss–Seidel smoothing.
    Gamg,
}

impl PressureSolver {
    /// Short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            PressureSolver::PcgDic => "PCG+DIC",
            PressureSolver::Gamg => "GAMG",
        }
    }
}

/// What the generated case runs: the step, the number of steps and the PISO settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcoSettings {
    /// Fixed step (s).
    pub dt: f64,
    /// Steps before the timed ones.
    pub warmup_steps: usize,
    /// Timed steps (the last ones).
    pub steps: usize,
    /// Pressure solver.
    pub pressure: PressureSolver,
    /// PISO correctors per step (`nCorrectors`).
    pub correctors: usize,
    /// Non-orthogonal correctors per PISO corrector (`nNonOrthogonalCorrectors`).
    pub non_orthogonal_correctors: usize,
    /// Absolute floor of the pressure solves (OpenFOAM's `tolerance` on the normalised
    /// residual; 0: `relTol` alone, as rodflow's relative tolerance). A run to steady state
    /// needs one: there the pressure correction's initial residual falls towards round-off
    /// and `relTol` alone asks for less than round-off (the solves then run to `maxIter`).
    pub pressure_floor: f64,
}

impl IcoSettings {
    /// rodflow's run of `cfg` at step `dt`: its warm-up and timed steps, PCG+DIC, 2 PISO
    /// correctors and no non-orthogonal correctors (the cavity anchor's settings).
    pub fn rodflow(cfg: &PoreConfig, dt: f64) -> Self {
        Self {
            dt,
            warmup_steps: cfg.warmup_steps,
            steps: cfg.steps,
            pressure: PressureSolver::PcgDic,
            correctors: 2,
            non_orthogonal_correctors: 0,
            pressure_floor: 0.0,
        }
    }

    /// All steps (warm-up + timed).
    pub fn total_steps(&self) -> usize {
        self.warmup_steps + self.steps
    }
}

/// The block layout of the generated mesh: stations along x and the channel's half-width at
/// each, cells per block along x, cells across y and z.
#[derive(Debug, Clone, PartialEq)]
pub struct PoreBlocks {
    /// x of the block boundaries (m), increasing, first 0 and last the channel length.
    pub x: Vec<f64>,
    /// Free half-width of the channel at each station of `x` (m).
    pub half_width: Vec<f64>,
    /// Channel height (m).
    pub height: f64,
    /// Cells along x in each block (one fewer entries than `x`).
    pub nx: Vec<usize>,
    /// Cells across y (every block).
    pub ny: usize,
    /// Cells along z (every block).
    pub nz: usize,
}

impl PoreBlocks {
    /// The layout for `cfg`: stations at the inlet, the ramps' ends and the outlet (a block of
    /// zero length is left out), x and z cells of size `cfg.spacing`, and `ny` from the fluid
    /// area (see the module doc).
    pub fn new(cfg: &PoreConfig) -> anyhow::Result<Self> {
        let c = &cfg.channel;
        let h = cfg.spacing;
        anyhow::ensure!(
            h > 0.0 && h.is_finite(),
            "pore mesh: spacing {h} must be > 0"
        );
        let (hw, ht) = (0.5 * c.width, 0.5 * c.throat_width);
        let xb = c.throat_x - 0.5 * c.throat_length;
        let xc = c.throat_x + 0.5 * c.throat_length;
        let xa = xb - c.taper_length;
        let xd = xc + c.taper_length;
        anyhow::ensure!(
            xa >= 0.0 && xd <= c.length && ht > 0.0 && ht < hw,
            "pore mesh: the constriction x ∈ [{xa:e}, {xd:e}] m must lie inside [0, {:e}] m with 0 < throat width < width",
            c.length
        );
        let all = [
            (0.0, hw),
            (xa, hw),
            (xb, ht),
            (xc, ht),
            (xd, hw),
            (c.length, hw),
        ];
        let tiny = 1e-9 * c.length;
        let mut x: Vec<f64> = Vec::new();
        let mut half_width = Vec::new();
        for &(xs, w) in &all {
            if x.last().is_none_or(|&last| xs - last > tiny) {
                x.push(xs);
                half_width.push(w);
            }
        }
        let mut nx = Vec::new();
        let mut area = 0.0;
        for k in 0..x.len() - 1 {
            let dx = x[k + 1] - x[k];
            let n = (dx / h).round() as usize;
            anyhow::ensure!(
                n >= 1,
                "pore mesh: block {k} is {dx:e} m long, shorter than half a cell of {h:e} m"
            );
            nx.push(n);
            area += dx * (half_width[k] + half_width[k + 1]);
        }
        let ny = ((area / (c.length * h)).round() as usize).max(1);
        let nz = ((c.height / h).round() as usize).max(1);
        Ok(Self {
            x,
            half_width,
            height: c.height,
            nx,
            ny,
            nz,
        })
    }

    /// Cells of the mesh: Σ over blocks of `nx · ny · nz`.
    pub fn cells(&self) -> usize {
        self.nx.iter().map(|n| n * self.ny * self.nz).sum()
    }

    /// Volume of the fluid region (m³): the trapezoids' area in the x–y plane times the height.
    pub fn fluid_volume(&self) -> f64 {
        (0..self.nx.len())
            .map(|k| (self.x[k + 1] - self.x[k]) * (self.half_width[k] + self.half_width[k + 1]))
            .sum::<f64>()
            * self.height
    }

    /// Vertices of the blocks (m): four per station, index `4 i + 2 t + s` for station `i`,
    /// side `s` (0: −y, 1: +y) and level `t` (0: z = 0, 1: z = height).
    pub fn vertices(&self) -> Vec<[f64; 3]> {
        let mut v = Vec::with_capacity(4 * self.x.len());
        for (i, &x) in self.x.iter().enumerate() {
            let w = self.half_width[i];
            for z in [0.0, self.height] {
                v.push([x, -w, z]);
                v.push([x, w, z]);
            }
        }
        v
    }

    /// The eight vertex indices of block `k` in blockMesh's order (bottom face
    /// counter-clockwise seen from +z, then the top face).
    fn hex(k: usize) -> [usize; 8] {
        let (a, b) = (4 * k, 4 * (k + 1));
        [a, b, b + 1, a + 1, a + 2, b + 2, b + 3, a + 3]
    }
}

/// The header every OpenFOAM dictionary starts with.
fn foam_header(class: &str, location: &str, object: &str) -> String {
    format!(
        "/* generated by rodflow's `cargo xtask bench` (xtask/src/anchors/pore_foam.rs) */\n\
         FoamFile\n{{\n    version     2.0;\n    format      ascii;\n    class       {class};\n    \
         location    \"{location}\";\n    object      {object};\n}}\n\n"
    )
}

/// `system/blockMeshDict` of the layout: vertices in metres, one hex block per segment,
/// patches `inlet` (x = 0), `outlet` (x = L) and `walls` (all y and z sides).
pub fn block_mesh_dict(b: &PoreBlocks) -> String {
    let mut s = foam_header("dictionary", "system", "blockMeshDict");
    s.push_str("convertToMeters 1;\n\nvertices\n(\n");
    for v in b.vertices() {
        let _ = writeln!(s, "    ({:e} {:e} {:e})", v[0], v[1], v[2]);
    }
    s.push_str(");\n\nblocks\n(\n");
    for (k, &n) in b.nx.iter().enumerate() {
        let h = PoreBlocks::hex(k).map(|i| i.to_string()).join(" ");
        let _ = writeln!(
            s,
            "    hex ({h}) ({n} {} {}) simpleGrading (1 1 1)",
            b.ny, b.nz
        );
    }
    s.push_str(");\n\nedges\n(\n);\n\nboundary\n(\n");
    let face = |f: [usize; 4]| format!("({} {} {} {})", f[0], f[1], f[2], f[3]);
    let last = b.nx.len() - 1;
    let [i0, _, _, i3, i4, _, _, i7] = PoreBlocks::hex(0);
    let _ = writeln!(
        s,
        "    inlet\n    {{\n        type patch;\n        faces ({});\n    }}",
        face([i0, i4, i7, i3])
    );
    let [_, o1, o2, _, _, o5, o6, _] = PoreBlocks::hex(last);
    let _ = writeln!(
        s,
        "    outlet\n    {{\n        type patch;\n        faces ({});\n    }}",
        face([o1, o2, o6, o5])
    );
    s.push_str("    walls\n    {\n        type wall;\n        faces\n        (\n");
    for k in 0..b.nx.len() {
        let [v0, v1, v2, v3, v4, v5, v6, v7] = PoreBlocks::hex(k);
        for f in [
            [v0, v1, v5, v4],
            [v3, v7, v6, v2],
            [v0, v3, v2, v1],
            [v4, v5, v6, v7],
        ] {
            let _ = writeln!(s, "            {}", face(f));
        }
    }
    s.push_str("        );\n    }\n);\n\nmergePatchPairs\n(\n);\n");
    s
}

/// `system/fvSolution`: the pressure solver and PISO correctors of `set`, tolerances as in
/// the module doc.
pub fn fv_solution(cfg: &PoreConfig, set: &IcoSettings) -> String {
    let (pressure, correctors) = (set.pressure, set.correctors);
    let non_orth = set.non_orthogonal_correctors;
    let ptol = cfg.solvers.pressure_tolerance;
    let utol = cfg.solvers.velocity_tolerance;
    let pfloor = set.pressure_floor;
    let p = match pressure {
        PressureSolver::PcgDic => "solver          PCG;\n        preconditioner  DIC;".to_string(),
        PressureSolver::Gamg => {
            "solver          GAMG;\n        smoother        GaussSeidel;".to_string()
        }
    };
    let mut s = foam_header("dictionary", "system", "fvSolution");
    let _ = write!(
        s,
        "solvers\n{{\n    p\n    {{\n        {p}\n        tolerance       {pfloor:e};\n        relTol          {ptol:e};\n        maxIter         5000;\n    }}\n\n    \
         pFinal\n    {{\n        $p;\n    }}\n\n    \
         U\n    {{\n        solver          PBiCGStab;\n        preconditioner  DILU;\n        tolerance       {utol:e};\n        relTol          0;\n        maxIter         5000;\n    }}\n}}\n\n\
         PISO\n{{\n    nCorrectors     {correctors};\n    nNonOrthogonalCorrectors {non_orth};\n    pRefCell        0;\n    pRefValue       0;\n}}\n"
    );
    s
}

/// `system/fvSchemes`: Euler in time, central differences; the explicit non-orthogonal
/// correction of the Laplacians is on (`corrected`): the ramps' cells are sheared by up to
/// atan(slope) (45° in the issue's channel).
pub fn fv_schemes() -> String {
    let mut s = foam_header("dictionary", "system", "fvSchemes");
    s.push_str(
        "ddtSchemes\n{\n    default         Euler;\n}\n\n\
         gradSchemes\n{\n    default         Gauss linear;\n}\n\n\
         divSchemes\n{\n    default         none;\n    div(phi,U)      Gauss linear;\n}\n\n\
         laplacianSchemes\n{\n    default         Gauss linear corrected;\n}\n\n\
         interpolationSchemes\n{\n    default         linear;\n}\n\n\
         snGradSchemes\n{\n    default         corrected;\n}\n",
    );
    s
}

/// `system/controlDict`: fixed `dt`, `steps` steps from t = 0, no field written (the end
/// state is read through the function objects), the flux through `inlet` and `outlet`
/// summed every step (`surfaceFieldValue`).
pub fn control_dict(dt: f64, steps: usize) -> String {
    let mut s = foam_header("dictionary", "system", "controlDict");
    let end = dt * steps as f64;
    let _ = write!(
        s,
        "application     icoFoam;\nstartFrom       startTime;\nstartTime       0;\nstopAt          endTime;\n\
         endTime         {end:e};\ndeltaT          {dt:e};\nwriteControl    timeStep;\nwriteInterval   {never};\n\
         purgeWrite      0;\nwriteFormat     ascii;\nwritePrecision  8;\nwriteCompression off;\n\
         timeFormat      general;\ntimePrecision   12;\nrunTimeModifiable false;\n\nfunctions\n{{\n",
        never = 10 * steps + 10
    );
    for patch in ["inlet", "outlet"] {
        let _ = write!(
            s,
            "    {patch}Flux\n    {{\n        type            surfaceFieldValue;\n        libs            (\"libfieldFunctionObjects.so\");\n        \
             writeControl    timeStep;\n        writeInterval   1;\n        log             false;\n        writeFields     false;\n        \
             regionType      patch;\n        name            {patch};\n        operation       sum;\n        fields          (phi);\n    }}\n"
        );
    }
    s.push_str("}\n");
    s
}

/// `0/U`: at rest; zero gradient on the open ends, no-slip on the walls.
fn u_field() -> String {
    let mut s = foam_header("volVectorField", "0", "U");
    s.push_str(
        "dimensions      [0 1 -1 0 0 0 0];\n\ninternalField   uniform (0 0 0);\n\nboundaryField\n{\n    \
         inlet\n    {\n        type            zeroGradient;\n    }\n    \
         outlet\n    {\n        type            zeroGradient;\n    }\n    \
         walls\n    {\n        type            noSlip;\n    }\n}\n",
    );
    s
}

/// `0/p` (kinematic, p/ρ): `inlet` at Δp / ρ, `outlet` at 0, zero gradient on the walls, 0
/// inside (rodflow starts from the same state).
fn p_field(cfg: &PoreConfig) -> String {
    let mut s = foam_header("volScalarField", "0", "p");
    let p_in = cfg.pressure_drop / cfg.density;
    let _ = write!(
        s,
        "dimensions      [0 2 -2 0 0 0 0];\n\ninternalField   uniform 0;\n\nboundaryField\n{{\n    \
         inlet\n    {{\n        type            fixedValue;\n        value           uniform {p_in:e};\n    }}\n    \
         outlet\n    {{\n        type            fixedValue;\n        value           uniform 0;\n    }}\n    \
         walls\n    {{\n        type            zeroGradient;\n    }}\n}}\n"
    );
    s
}

/// `constant/transportProperties`: ν of `cfg`.
fn transport_properties(cfg: &PoreConfig) -> String {
    let mut s = foam_header("dictionary", "constant", "transportProperties");
    let _ = writeln!(s, "nu              [0 2 -1 0 0 0 0] {:e};", cfg.nu);
    s
}

/// Writes the complete icoFoam case for `cfg` into `dir` (created; files overwritten): mesh,
/// initial fields, ν, the steps and solvers of `set`. Returns the block layout.
pub fn write_pore_case(
    dir: &Path,
    cfg: &PoreConfig,
    set: &IcoSettings,
) -> anyhow::Result<PoreBlocks> {
    let (dt, steps) = (set.dt, set.total_steps());
    anyhow::ensure!(
        dt > 0.0 && dt.is_finite() && steps > 0 && set.correctors > 0,
        "icoFoam pore case: Δt {dt:e} s must be > 0, steps {steps} > 0, correctors {} > 0",
        set.correctors
    );
    let blocks = PoreBlocks::new(cfg)?;
    let files = [
        ("system/blockMeshDict", block_mesh_dict(&blocks)),
        ("system/controlDict", control_dict(dt, steps)),
        ("system/fvSchemes", fv_schemes()),
        ("system/fvSolution", fv_solution(cfg, set)),
        ("constant/transportProperties", transport_properties(cfg)),
        ("0/U", u_field()),
        ("0/p", p_field(cfg)),
    ];
    for (name, text) in files {
        let path = dir.join(name);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::write(&path, text)?;
    }
    Ok(blocks)
}

/// The cumulative `ExecutionTime` (process CPU seconds) printed after each step of an
/// icoFoam log, in order.
pub fn execution_times(log: &str) -> Vec<f64> {
    log.lines()
        .filter_map(|l| l.strip_prefix("ExecutionTime ="))
        .filter_map(|r| r.split_whitespace().next()?.parse().ok())
        .collect()
}

/// The value column of the last row of a function object's `.dat` file (`# Time value`).
pub fn last_dat_value(text: &str) -> Option<f64> {
    text.lines()
        .rev()
        .find(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
}

/// The maximum Courant number icoFoam printed at the start of each step, in order.
pub fn max_courant_numbers(log: &str) -> Vec<f64> {
    log.lines()
        .filter(|l| l.starts_with("Courant Number mean:"))
        .filter_map(|l| l.split("max:").nth(1)?.trim().parse().ok())
        .collect()
}

/// Figures of one icoFoam run of the pore case.
#[derive(Debug, Clone, PartialEq)]
pub struct IcoPoreRun {
    /// The mesh's cells.
    pub cells: usize,
    /// The block layout.
    pub blocks: PoreBlocks,
    /// What was run.
    pub settings: IcoSettings,
    /// Steps icoFoam completed.
    pub steps_done: usize,
    /// False when icoFoam stopped early (a floating-point exception of a diverged run).
    pub completed: bool,
    /// Wall time of the whole icoFoam process (start-up, mesh and field reading included), s.
    pub wall_seconds: f64,
    /// Cumulative CPU seconds (`ExecutionTime`) after each completed step.
    pub cpu_after_step: Vec<f64>,
    /// Maximum Courant number at the start of each step (step 1's is 0: at rest).
    pub max_courant: Vec<f64>,
    /// Mean pressure iterations per step (all correctors).
    pub pressure_iterations: f64,
    /// Mean momentum iterations per step (Ux + Uy + Uz).
    pub velocity_iterations: f64,
    /// Volumetric flow rate in through the inlet after the last step (m³/s).
    pub inlet_flow: f64,
    /// Volumetric flow rate out through the outlet after the last step (m³/s).
    pub outlet_flow: f64,
    /// The case directory (logs inside).
    pub dir: PathBuf,
}

impl IcoPoreRun {
    /// icoFoam's CPU seconds over the timed steps (the last `settings.steps`; difference of
    /// `ExecutionTime`, which includes the first warm-up step's when there is none).
    pub fn timed_cpu_seconds(&self) -> f64 {
        let n = self.cpu_after_step.len();
        let from = self.settings.warmup_steps.min(n.saturating_sub(1));
        match (from, n) {
            (_, 0) => f64::NAN,
            (0, _) => self.cpu_after_step[n - 1],
            (f, _) => self.cpu_after_step[n - 1] - self.cpu_after_step[f - 1],
        }
    }

    /// Steps counted by [`IcoPoreRun::timed_cpu_seconds`].
    pub fn timed_steps(&self) -> usize {
        let n = self.cpu_after_step.len();
        n - self.settings.warmup_steps.min(n.saturating_sub(1))
    }

    /// Cell-steps per second of the timed steps (CPU time).
    pub fn timed_rate(&self) -> f64 {
        (self.cells * self.timed_steps()) as f64 / self.timed_cpu_seconds()
    }

    /// Cell-steps per second of the whole process (wall time, start-up included).
    pub fn whole_rate(&self) -> f64 {
        (self.cells * self.steps_done) as f64 / self.wall_seconds
    }

    /// True when the run completed and its last maximum Courant number is within a factor
    /// `growth` of the largest one of its first half (a diverging PISO run grows by orders of
    /// magnitude within a few steps).
    pub fn stable(&self, growth: f64) -> bool {
        let c = &self.max_courant;
        if !self.completed || c.len() < 2 || !c.iter().all(|v| v.is_finite()) {
            return false;
        }
        let early = c[..c.len().div_ceil(2)].iter().copied().fold(0.0, f64::max);
        c[c.len() - 1] <= growth * early
    }
}

/// Writes the pore case for `cfg` and `set` in a temporary directory named after `label`,
/// meshes it and runs icoFoam in one process, timing the process. A run that icoFoam ends
/// early (a diverged run's floating-point exception) is returned with `completed` false;
/// errors (never panics) when OpenFOAM is missing, meshing fails or the log is unreadable.
/// The logs stay in the directory.
pub fn run_pore_icofoam(
    cfg: &PoreConfig,
    set: &IcoSettings,
    label: &str,
) -> anyhow::Result<IcoPoreRun> {
    anyhow::ensure!(openfoam_installed(), "OpenFOAM is not installed");
    let work = std::env::temp_dir().join(format!(
        "rodflow-icofoam-pore-{}-{label}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&work);
    let steps = set.total_steps();
    let blocks = write_pore_case(&work, cfg, set)?;
    let script = format!(
        "set +u; [ -f {FOAM_BASHRC} ] && source {FOAM_BASHRC} >/dev/null 2>&1; \
         blockMesh > log.blockMesh 2>&1 || {{ echo blockMesh_failed; exit 1; }}; \
         s=$(date +%s.%N); icoFoam > log.icoFoam 2>&1; rc=$?; e=$(date +%s.%N); \
         echo \"ico_rc=$rc\"; echo \"wall_s=$(awk \"BEGIN{{print $e - $s}}\")\""
    );
    let out = Command::new("bash")
        .arg("-c")
        .arg(&script)
        .current_dir(&work)
        .output()?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    anyhow::ensure!(
        out.status.success(),
        "blockMesh failed in {} (see log.blockMesh):\n{stdout}{}",
        work.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let field = |key: &str| -> anyhow::Result<f64> {
        stdout
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|s| s.trim().parse::<f64>().ok())
            .ok_or_else(|| anyhow::anyhow!("no `{key}` from the icoFoam run in {}", work.display()))
    };
    let wall_seconds = field("wall_s=")?;
    let completed = field("ico_rc=")? == 0.0;
    let log_path = work.join("log.icoFoam");
    let text = std::fs::read_to_string(&log_path)?;
    let cpu_after_step = execution_times(&text);
    let max_courant = max_courant_numbers(&text);
    let steps_done = cpu_after_step.len();
    anyhow::ensure!(
        !completed || steps_done == steps,
        "icoFoam ran {steps_done} steps, expected {steps}; log in {}",
        work.display()
    );
    let (pressure_iterations, velocity_iterations) =
        match parse_icofoam_log(&text, &log_path.display().to_string()) {
            Ok(l) => (l.pressure_iterations, l.velocity_iterations),
            Err(_) => (f64::NAN, f64::NAN),
        };
    let flux = |patch: &str| -> f64 {
        let p = work
            .join("postProcessing")
            .join(format!("{patch}Flux"))
            .join("0")
            .join("surfaceFieldValue.dat");
        std::fs::read_to_string(&p)
            .ok()
            .and_then(|t| last_dat_value(&t))
            .unwrap_or(f64::NAN)
    };
    Ok(IcoPoreRun {
        cells: blocks.cells(),
        blocks,
        settings: *set,
        steps_done,
        completed,
        wall_seconds,
        cpu_after_step,
        max_courant,
        pressure_iterations,
        velocity_iterations,
        // OpenFOAM's boundary fluxes point out of the domain.
        inlet_flow: -flux("inlet"),
        outlet_flow: flux("outlet"),
        dir: work,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Parses the `vertices ( (x y z) … );` list of a blockMeshDict.
    fn parse_vertices(text: &str) -> Vec<[f64; 3]> {
        let start = text.find("vertices").expect("a vertices entry");
        let body = &text[start..];
        let end = body.find(");").expect("the vertices list ends");
        body[..end]
            .lines()
            .filter_map(|l| {
                let l = l.trim().strip_prefix('(')?.strip_suffix(')')?;
                let v: Vec<f64> = l
                    .split_whitespace()
                    .map(|s| s.parse().expect("a number"))
                    .collect();
                Some([v[0], v[1], v[2]])
            })
            .collect()
    }

    /// The cells of each `hex (…) (nx ny nz)` line of a blockMeshDict.
    fn parse_block_cells(text: &str) -> Vec<usize> {
        text.lines()
            .filter(|l| l.trim_start().starts_with("hex"))
            .map(|l| {
                let counts = l.split(") (").nth(1).expect("cell counts");
                let counts = counts.split(')').next().expect("closing bracket");
                counts
                    .split_whitespace()
                    .map(|s| s.parse::<usize>().expect("an integer"))
                    .product()
            })
            .collect()
    }

    #[test]
    fn block_mesh_vertices_follow_the_constriction() {
        let cfg = PoreConfig::issue(0);
        let c = cfg.channel;
        let text = block_mesh_dict(&PoreBlocks::new(&cfg).expect("valid layout"));
        let v = parse_vertices(&text);
        // The breakpoints straight from the spec: inlet, ramp start, throat start and end,
        // ramp end, outlet.
        let xb = c.throat_x - 0.5 * c.throat_length;
        let xc = c.throat_x + 0.5 * c.throat_length;
        let (hw, ht) = (0.5 * c.width, 0.5 * c.throat_width);
        let stations = [
            (0.0, hw),
            (xb - c.taper_length, hw),
            (xb, ht),
            (xc, ht),
            (xc + c.taper_length, hw),
            (c.length, hw),
        ];
        assert_eq!(
            v.len(),
            4 * stations.len(),
            "vertices: expected {} (4 per station), got {}",
            4 * stations.len(),
            v.len()
        );
        let tol = 1e-6 * c.length;
        for (i, &(x, w)) in stations.iter().enumerate() {
            for (t, z) in [0.0, c.height].into_iter().enumerate() {
                for (s, y) in [-w, w].into_iter().enumerate() {
                    let got = v[4 * i + 2 * t + s];
                    let want = [x, y, z];
                    let err = (0..3).map(|a| (got[a] - want[a]).abs()).fold(0.0, f64::max);
                    assert!(
                        err <= tol,
                        "vertex {}: reference {want:?}, measured {got:?}, |Δ| {err:e} > tolerance {tol:e} m",
                        4 * i + 2 * t + s
                    );
                }
            }
        }
    }

    #[test]
    fn cell_count_is_the_sum_of_the_blocks() {
        let cfg = PoreConfig::issue(0);
        let b = PoreBlocks::new(&cfg).expect("valid layout");
        let per_block = parse_block_cells(&block_mesh_dict(&b));
        let sum: usize = per_block.iter().sum();
        assert_eq!(
            per_block.len(),
            5,
            "blocks: reference 5, measured {}",
            per_block.len()
        );
        assert_eq!(
            sum,
            b.cells(),
            "cells: reference Σ blocks {sum}, measured PoreBlocks::cells {}, tolerance 0",
            b.cells()
        );
        // 44 + 12 + 8 + 12 + 44 cells along x; ny from the fluid area 1080 µm² / (60 µm · h).
        let want = 120 * 36 * 40;
        assert_eq!(
            sum, want,
            "cells: reference {want} (120 × 36 × 40), measured {sum}, tolerance 0"
        );
        // As many cells as the fluid volume holds cells of size h, to within a y row.
        let fluid = b.fluid_volume() / cfg.spacing.powi(3);
        let tol = (120 * 40) as f64;
        assert!(
            (sum as f64 - fluid).abs() <= tol,
            "cells vs fluid volume / h³: reference {fluid:.0}, measured {sum}, tolerance {tol}"
        );
    }

    #[test]
    fn case_files_are_written() {
        let cfg = PoreConfig::issue(0);
        let dir =
            std::env::temp_dir().join(format!("rodflow-pore-case-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        write_pore_case(&dir, &cfg, &IcoSettings::rodflow(&cfg, 5.5e-5)).expect("case written");
        for f in [
            "system/blockMeshDict",
            "system/controlDict",
            "system/fvSchemes",
            "system/fvSolution",
            "constant/transportProperties",
            "0/U",
            "0/p",
        ] {
            let p = dir.join(f);
            let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            assert!(
                len > 0,
                "{}: reference a non-empty file, measured {len} bytes",
                p.display()
            );
        }
        let cd = std::fs::read_to_string(dir.join("system/controlDict")).expect("controlDict");
        assert!(
            cd.contains("deltaT          5.5e-5;"),
            "controlDict: reference `deltaT 5.5e-5`, measured:\n{cd}"
        );
        let p = std::fs::read_to_string(dir.join("0/p")).expect("0/p");
        assert!(
            p.contains("uniform 9e-3;"),
            "0/p: reference inlet 9 Pa / 1000 kg/m³ = `uniform 9e-3`, measured:\n{p}"
        );
        let fvs = std::fs::read_to_string(dir.join("system/fvSolution")).expect("fvSolution");
        assert!(
            fvs.contains("relTol          1e-8;") && fvs.contains("PCG"),
            "fvSolution: reference PCG with relTol 1e-8, measured:\n{fvs}"
        );
        assert!(
            fvs.contains("tolerance       0e0;\n        relTol          1e-8;"),
            "fvSolution: reference p `tolerance 0` (relTol alone) for rodflow's settings, measured:\n{fvs}"
        );
        let floored = IcoSettings {
            pressure_floor: 1e-12,
            ..IcoSettings::rodflow(&cfg, 5.5e-5)
        };
        let fvf = fv_solution(&cfg, &floored);
        assert!(
            fvf.contains("tolerance       1e-12;\n        relTol          1e-8;"),
            "fvSolution: reference p `tolerance 1e-12` with the floor set, measured:\n{fvf}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn parses_execution_times_and_dat_rows() {
        let log = "Time = 1e-05\n\nCourant Number mean: 0 max: 0\nExecutionTime = 0.52 s  ClockTime = 1 s\n\nTime = 2e-05\nExecutionTime = 1.25 s  ClockTime = 1 s\n";
        let t = execution_times(log);
        assert_eq!(
            t,
            vec![0.52, 1.25],
            "ExecutionTime: reference [0.52, 1.25], measured {t:?}"
        );
        let dat =
            "# Surface field value\n# Time          sum(phi)\n1e-05\t-1.5e-13\n2e-05\t-3.25e-13\n";
        let q = last_dat_value(dat);
        assert_eq!(
            q,
            Some(-3.25e-13),
            "last dat value: reference -3.25e-13, measured {q:?}"
        );
        let co = max_courant_numbers(
            "Courant Number mean: 0 max: 0\nCourant Number mean: 0.2 max: 1.31\n",
        );
        assert_eq!(
            co,
            vec![0.0, 1.31],
            "max Courant: reference [0, 1.31], measured {co:?}"
        );
    }
}

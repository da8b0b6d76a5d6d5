//! `tibiafmu` command line: glue between the subject file, the core library and the user.
//! With `--json` each command prints exactly one JSON document on stdout.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use serde_json::json;

use tibiafmu::beam as reductions;
use tibiafmu::beam::free_free;
use tibiafmu::beam::{BeamModel, ModelOptions, Variant};
use tibiafmu::estimation::{calibrate, CalibrationOptions, CalibrationResult, FrequencyData};
use tibiafmu::material::MaterialValues;
use tibiafmu::reduction::{ModeSpec, ReducedModel, ReductionSettings};
use tibiafmu::runtime::Hold;
use tibiafmu::runtime::{LoadFrame, LoadTable};
use tibiafmu::runtime::{Outputs, Simulation};
use tibiafmu::section::{SectionOptions, ShearMethod, TorsionMethod};
use tibiafmu::subject::Subject;

#[derive(Parser)]
#[command(
    name = "tibiafmu",
    version,
    about = "Per-subject flexible human tibia: beam FE from section contours, free-free modes, Bayesian calibration"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Args, Clone)]
struct ModelArgs {
    /// Subject file (JSON), or `default` for the embedded default subject.
    #[arg(long, default_value = "default")]
    subject: String,
    /// Elements per station interval (1 = one element between adjacent sections, as the seed).
    #[arg(long, default_value_t = 1)]
    elements_per_segment: usize,
    /// How the torsion constant is computed from the contours.
    #[arg(long, value_enum, default_value_t = TorsionMethod::PrandtlFe)]
    torsion: TorsionMethod,
    /// How the Timoshenko shear coefficients are computed from the contours.
    #[arg(long, value_enum, default_value_t = ShearMethod::Cowper)]
    shear: ShearMethod,
    /// Print one JSON document on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Free-free elastic modes with their type and energy fractions.
    Modes {
        #[command(flatten)]
        model: ModelArgs,
        /// Number of elastic modes to list.
        #[arg(long, default_value_t = 12)]
        count: usize,
        /// A model simplification of seed 000 section 5.
        #[arg(long, value_enum)]
        variant: Option<Variant>,
        /// Calibrate against this measurement file (or `thomsen1990`) first and report the
        /// calibrated modes.
        #[arg(long)]
        data: Option<PathBuf>,
    },
    /// Bayesian calibration of E1, E2, rho1, rho2, rho3 against measured frequencies.
    Calibrate {
        #[command(flatten)]
        model: ModelArgs,
        /// Measurement file (the shape of thomsen1990_excised_tibia.json), or `thomsen1990`
        /// for the bundled table 1 of the seed.
        #[arg(long)]
        data: PathBuf,
    },
    /// Effect of the seed's model reductions (a)-(g) on the six lowest flexural frequencies.
    Reductions {
        #[command(flatten)]
        model: ModelArgs,
        /// Calibrate against this measurement file (or `thomsen1990`) first (default: prior
        /// mean materials).
        #[arg(long)]
        data: Option<PathBuf>,
    },
    /// Section properties per station and material.
    Sections {
        #[command(flatten)]
        model: ModelArgs,
    },
    /// Craig–Bampton reduced flexible tibia; writes the reduced model file (the FMU's resource).
    Reduce {
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        reduction: ReductionArgs,
        #[command(flatten)]
        solid: SolidArgs,
        /// Where to write the reduced model (JSON).
        #[arg(short = 'o', long)]
        output: Option<PathBuf>,
    },
    /// Time-domain response to a joint-load table, in process (no FMU): gauge strains and
    /// sensor accelerations.
    Simulate {
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        reduction: ReductionArgs,
        #[command(flatten)]
        solid: SolidArgs,
        /// Use this reduced model file instead of reducing the subject.
        #[arg(long)]
        reduced: Option<PathBuf>,
        /// Load table (CSV).
        #[arg(long)]
        loads: PathBuf,
        /// Layout of the load table.
        #[arg(long, value_enum, default_value_t = LoadFrame::Body)]
        frame: LoadFrame,
        /// Communication step [s].
        #[arg(long, default_value_t = 1e-3)]
        step: f64,
        /// Inputs between steps: `first` = linear between table rows (exact first-order
        /// hold), `zero` = held at the value at the step's start (what a master does that
        /// sets inputs without derivatives).
        #[arg(long, value_enum, default_value_t = HoldArg::First)]
        hold: HoldArg,
        /// Start from the static (inertia-relief) deflection under the first row's loads
        /// instead of at rest, so the run does not ring at the start.
        #[arg(long)]
        start_in_equilibrium: bool,
        /// Output table (CSV, strains in microstrain, accelerations in m/s²).
        #[arg(short = 'o', long)]
        output: Option<PathBuf>,
    },
    /// Loft the subject's solid (tetrahedral) twin from its section contours and write it as
    /// Gmsh MSH 2.2 (element sets cortical/cancellous, node sets knee/ankle).
    SolidMesh {
        #[command(flatten)]
        model: ModelArgs,
        /// Mesh density: 0 coarse, 1 medium, 2 fine.
        #[arg(long, default_value_t = 1)]
        mesh_level: usize,
        /// The .msh file to write.
        #[arg(short = 'o', long)]
        output: PathBuf,
    },
    /// Package the subject's reduced tibia as an FMI 2.0 Co-Simulation FMU.
    Package {
        #[command(flatten)]
        model: ModelArgs,
        #[command(flatten)]
        reduction: ReductionArgs,
        #[command(flatten)]
        solid: SolidArgs,
        /// The .fmu to write (atomically).
        #[arg(short = 'o', long)]
        output: PathBuf,
        /// Leg: mesh `STATIONS,AROUND,LAYERS` (seed 001: 11,7,2).
        #[arg(long, default_value = "11,7,2")]
        leg_mesh: String,
        /// Leg: spacing of the basis' training frequencies over 0-1200 Hz [Hz].
        #[arg(long, default_value_t = 50.0)]
        leg_training_step: f64,
        /// Leg: relative singular value below which basis vectors are dropped.
        #[arg(long, default_value_t = 1e-3)]
        leg_tolerance: f64,
        /// The FMU shared library (default: libtibiafmu_fmu.so beside this executable, or
        /// TIBIAFMU_FMU_LIBRARY).
        #[arg(long)]
        library: Option<PathBuf>,
    },
    /// Run an FMU through the FMI 2.0 C ABI (libloading driver) on a joint-load table.
    Cosim {
        /// The .fmu to run.
        #[arg(long)]
        fmu: PathBuf,
        /// Load table (CSV).
        #[arg(long)]
        loads: PathBuf,
        #[arg(long, value_enum, default_value_t = LoadFrame::Body)]
        frame: LoadFrame,
        /// Communication step [s].
        #[arg(long, default_value_t = 1e-3)]
        step: f64,
        /// Output table (CSV: t and every output variable).
        #[arg(short = 'o', long)]
        output: Option<PathBuf>,
        /// Gauge to report and plot.
        #[arg(long, default_value = "anteromedial_midshaft")]
        gauge: String,
        /// Write an SVG plot of the gauge's principal and max-shear strains.
        #[arg(long)]
        plot: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Accelerance for a run of seed 001: runs 1-3 the tibia alone on pinned ends, runs 4-8
    /// the viscoelastic leg (fibula, flesh, interosseous ligament, end supports).
    Frf {
        #[command(flatten)]
        model: ModelArgs,
        /// `tibia` or `leg` (runs 1-3 are the tibia alone under either).
        #[arg(long = "model", default_value = "leg")]
        which: String,
        /// Seed 001 run number.
        #[arg(long)]
        run: usize,
        /// Frequencies over (0, 1000] Hz.
        #[arg(long, default_value_t = 50)]
        points: usize,
        /// `modal` (pinned modes to 5 kHz + static residual, exact for pinned ends), `full`
        /// (complex solve) or `auto` (modal when pinned, full when elastic).
        #[arg(long, default_value = "auto")]
        method: String,
        /// End supports: `pinned`, or elastic springs `TRANSLATIONAL,ROTATIONAL` (N/m, N m/rad).
        #[arg(long, default_value = "pinned")]
        supports: String,
        /// Read through a strapped accelerometer: `MASS,STIFFNESS,DAMPING` (kg, N/m, N s/m).
        #[arg(long, value_delimiter = ',')]
        sensor_mount: Option<Vec<f64>>,
        /// Leg runs: where the accelerometer sits, `bone` (at the drive point) or `skin` (over it).
        #[arg(long, default_value = "bone")]
        sensor: String,
        /// Leg mesh `STATIONS,AROUND,LAYERS` (seed 001: 11,7,2 = 15 hexahedra per segment).
        #[arg(long, value_delimiter = ',', default_values_t = [11usize, 7, 2])]
        mesh: Vec<usize>,
        /// Also write a PNG of all eight runs side by side (as the seed's figures).
        #[arg(long)]
        png: Option<PathBuf>,
    },
    /// Sim-to-real gap diagnosis: where the model disagrees with measurements, which effect of
    /// the library explains it (ranked by Bayesian evidence), how far the gap shrinks on
    /// held-out data.
    Diagnose {
        #[command(flatten)]
        model: ModelArgs,
        /// `tibia`: the beam model (natural frequencies, FRFs through their peaks, strain series
        /// under their joint loads); `leg`: seed 001's viscoelastic leg (FRFs, point by point).
        #[arg(long = "model", default_value = "tibia")]
        which: String,
        /// Measurement file (see README, "Gap diagnosis"), or `thomsen1990` for seed 000's table 1.
        #[arg(long)]
        data: PathBuf,
        /// `--model leg`: the seed 001 run (4-8) whose laws and end conditions are the base model.
        #[arg(long, default_value_t = 6)]
        run: usize,
        /// `--model leg`: leg mesh STATIONS,AROUND,LAYERS.
        #[arg(long, value_delimiter = ',', default_value = "11,7,2")]
        leg_mesh: Vec<usize>,
        /// Comma-separated effect names (default: the whole library).
        #[arg(long, value_delimiter = ',')]
        effects: Option<Vec<String>>,
        /// Also write a Markdown report with SVG plots into this directory.
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// Proof on withheld effects: synthetic data from a richer truth (each effect switched on
    /// in turn, finer mesh, noise), diagnosed with the effect withheld, scored.
    DiagnoseBench {
        #[command(flatten)]
        model: ModelArgs,
        /// Replicates per truth and noise level.
        #[arg(long, default_value_t = 10)]
        replicates: usize,
        /// Noise levels as multiples of the seed's sd.
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        noise: Vec<f64>,
        /// Seed of the random draws (runs are reproducible).
        #[arg(long, default_value_t = 2026)]
        seed: u64,
        /// Comma-separated effects to use as truths and candidates (default: the whole library).
        #[arg(long, value_delimiter = ',')]
        effects: Option<Vec<String>>,
        /// Kinds of synthetic data: natural frequencies, tibia FRFs, gauge strains under the
        /// bundled walk, leg FRFs.
        #[arg(long, value_enum, value_delimiter = ',', default_value = "frequencies,frf")]
        data: Vec<tibiafmu::diagnosis::bench::DataKind>,
    },
    /// Write the embedded default subject, or check a subject file.
    Subject {
        /// Print the embedded default subject as JSON (a starting point for your own).
        #[arg(long)]
        default: bool,
        /// Validate this subject file and summarise it.
        #[arg(long, conflicts_with = "default")]
        check: Option<PathBuf>,
    },
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum HoldArg {
    Zero,
    First,
}

/// Which body to reduce: the beam, or the subject's lofted solid (tetrahedral) twin.
#[derive(Args, Clone)]
struct SolidArgs {
    /// `tibia` (Timoshenko beam), `solid` (lofted tetrahedral twin, or `--mesh`, sparse
    /// Craig–Bampton) or, for `package`, `leg` (seed 001's viscoelastic leg on elastic supports, parameters the B
    /// values and the supports).
    #[arg(long = "model", value_enum, default_value_t = BodyKind::Tibia)]
    body: BodyKind,
    /// Solid mesh density: 0 coarse, 1 medium, 2 fine (see README "Solid tibia").
    #[arg(long, default_value_t = 1)]
    mesh_level: usize,
    /// How the knee and ankle ports hold the end faces of the solid.
    #[arg(long, value_enum, default_value_t = CouplingArg::Rigid)]
    coupling: CouplingArg,
    /// Use this tetrahedral mesh (.msh or .inp; element sets `cortical`/`cancellous`, node
    /// sets `knee`/`ankle`) instead of lofting the subject's contours.
    #[arg(long)]
    mesh: Option<PathBuf>,
    /// Metres per mesh-file unit (0.001 for millimetres).
    #[arg(long, default_value_t = 1.0)]
    mesh_scale: f64,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum BodyKind {
    Tibia,
    Solid,
    Leg,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum CouplingArg {
    /// RBE2-like: the face moves rigidly with the port.
    Rigid,
    /// RBE3-like: the port moves as the face's weighted average; no stiffening.
    Averaging,
}

impl SolidArgs {
    /// Switches the settings to the solid twin when asked.
    fn apply(&self, s: &mut ReductionSettings) -> Result<()> {
        if self.body == BodyKind::Leg {
            anyhow::bail!("--model leg: this command reduces the tibia (beam or solid); the leg is packaged by `package --model leg`");
        }
        if self.body == BodyKind::Solid {
            if self.mesh_level > 2 {
                anyhow::bail!("--mesh-level must be 0, 1 or 2, found {}", self.mesh_level);
            }
            let coupling = match self.coupling {
                CouplingArg::Rigid => tibiafmu::solid::Coupling::Rigid,
                CouplingArg::Averaging => tibiafmu::solid::Coupling::Averaging,
            };
            s.inertia_relief_vectors = false;
            let mesh_file = match &self.mesh {
                Some(p) => Some(tibiafmu::reduction::MeshFile::new(&p.display().to_string(), self.mesh_scale).map_err(anyhow::Error::msg)?),
                None => None,
            };
            s.solid = Some(tibiafmu::reduction::SolidSettings {
                mesh: tibiafmu::solid::LoftOptions::level(self.mesh_level),
                coupling,
                mesh_file,
            });
        } else if self.mesh.is_some() {
            anyhow::bail!("--mesh needs --model solid");
        }
        Ok(())
    }
}

/// The subject's reduced model, the beam's or the solid twin's. The solid's reduction can take
/// minutes: progress on stderr, its time and memory returned.
fn reduce_body(subject: &Subject, settings: &ReductionSettings) -> Result<(ReducedModel, Option<tibiafmu::reduction::ReductionReport>)> {
    Ok(match &settings.solid {
        Some(sol) => {
            let (rm, r) = tibiafmu::reduction::build_reporting(subject, settings, sol, true).context("reducing the solid model")?;
            (rm, Some(r))
        }
        None => (ReducedModel::build(subject, settings).context("reducing the model")?, None),
    })
}

#[derive(Args, Clone)]
struct ReductionArgs {
    /// Number of fixed-interface modes (seed 002 used 10).
    #[arg(long, conflicts_with = "cutoff_hz")]
    modes: Option<usize>,
    /// Keep fixed-interface modes up to 4x this frequency, so free-free modes below it are
    /// accurate to 0.5 % (default 3000 Hz).
    #[arg(long)]
    cutoff_hz: Option<f64>,
    /// Modal damping ratio of the elastic modes.
    #[arg(long, default_value_t = tibiafmu::reduction::DEFAULT_DAMPING)]
    damping: f64,
    /// Calibrate the materials against this measurement file (or `thomsen1990`) first.
    #[arg(long)]
    data: Option<PathBuf>,
}

fn reduction_settings(args: &ModelArgs, r: &ReductionArgs, subject: &Subject, model: &BeamModel) -> Result<ReductionSettings> {
    let mut s = ReductionSettings::for_subject(subject);
    s.modes = match (r.modes, r.cutoff_hz) {
        (Some(n), _) => ModeSpec::Count(n),
        (None, Some(f)) => ModeSpec::CutoffHz(f),
        (None, None) => s.modes,
    };
    s.damping_ratio = r.damping;
    s.elements_per_segment = args.elements_per_segment;
    s.torsion = args.torsion;
    s.shear = args.shear;
    if let Some(d) = &r.data {
        s.materials = run_calibration(subject, model, d)?.values.to_vec();
    }
    Ok(s)
}

/// The seed-001 shaker and accelerometer: the anteromedial midshaft gauge point, loaded and
/// read along the radial direction from the compact bone's centroid.
fn drive_point(subject: &Subject, model: &BeamModel) -> Result<tibiafmu::viscoelastic::DrivePoint> {
    let g = subject
        .gauge("anteromedial_midshaft")
        .ok_or_else(|| anyhow::anyhow!("the subject has no gauge `anteromedial_midshaft` to drive the FRF at"))?;
    let c = model.sections[g.station].materials[0].map(|m| m.centroid).unwrap_or([0.0, 0.0]);
    let (dx, dz) = (g.point[0] - c[0], g.point[1] - c[1]);
    let n = (dx * dx + dz * dz).sqrt();
    Ok(tibiafmu::viscoelastic::DrivePoint { node: model.station_node(g.station), arm: g.point, direction: [dx / n, 0.0, dz / n] })
}

/// `pinned` or `TRANSLATIONAL,ROTATIONAL`.
fn parse_supports(supports: &str) -> Result<Option<[f64; 2]>> {
    if supports == "pinned" {
        return Ok(None);
    }
    let v: Vec<f64> = supports
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow::anyhow!("--supports must be `pinned` or TRANSLATIONAL,ROTATIONAL, found `{supports}`"))?;
    let [translational, rotational] = v[..] else {
        anyhow::bail!("--supports needs two stiffnesses TRANSLATIONAL,ROTATIONAL, found `{supports}`")
    };
    Ok(Some([translational, rotational]))
}

/// Runs 1-3: the Timoshenko tibia alone.
fn tibia_run_frf(
    args: &ModelArgs,
    run: usize,
    method: &str,
    supports: Option<[f64; 2]>,
    mount: Option<&tibiafmu::viscoelastic::SensorMount>,
    f: &[f64],
) -> Result<(tibiafmu::viscoelastic::Frf, String)> {
    let (subject, model) = build(args, None)?;
    let law = tibiafmu::viscoelastic::seed_bone_law(run).map_err(anyhow::Error::msg)?;
    let sup = match supports {
        None => tibiafmu::viscoelastic::Supports::Pinned,
        Some([translational, rotational]) => tibiafmu::viscoelastic::Supports::Elastic { translational, rotational },
    };
    let tibia = tibiafmu::viscoelastic::PinnedTibia::supported(&model, &subject.materials.values(), law, sup)?;
    let point = drive_point(&subject, &model)?;
    let method = match method {
        "auto" if sup == tibiafmu::viscoelastic::Supports::Pinned => "modal",
        "auto" => "full",
        m => m,
    };
    let frf = match method {
        "modal" => tibia.modal(&point, model.ndof(), f, 5000.0)?,
        "full" => tibia.full(&point, model.ndof(), f)?,
        other => anyhow::bail!("--method for runs 1-3 must be `auto`, `modal` or `full`, found `{other}`"),
    };
    let frf = match mount {
        Some(m) => frf.through_mount(m),
        None => frf,
    };
    let ends = if supports.is_some() { "elastic" } else { "pinned" };
    Ok((frf, format!("tibia alone ({method}), {ends} ends, drive point anteromedial_midshaft")))
}

/// Runs 4-8: the viscoelastic leg.
#[allow(clippy::too_many_arguments)]
fn leg_run_frf(
    args: &ModelArgs,
    run: usize,
    method: &str,
    supports: Option<[f64; 2]>,
    site: tibiafmu::leg::SensorSite,
    mount: Option<&tibiafmu::viscoelastic::SensorMount>,
    density: tibiafmu::leg::MeshDensity,
    f: &[f64],
) -> Result<(tibiafmu::viscoelastic::Frf, String)> {
    use tibiafmu::viscoelastic::{ElasticSupports, EndConditions};
    let subject = load_subject(&args.subject)?;
    let mut law = tibiafmu::viscoelastic::seed_run(run).map_err(anyhow::Error::msg)?;
    if let Some([translational, rotational]) = supports {
        let e = ElasticSupports { translational, rotational, translational_damping: 0.0, rotational_damping: 0.0 };
        e.validate().map_err(|e| anyhow::anyhow!("--supports: {e}"))?;
        law.ends = EndConditions::Elastic(e);
    }
    let test = tibiafmu::leg::LegTest::for_run(&subject, density, &law).context("building the leg model")?;
    let method = if method == "auto" { "reduced" } else { method };
    let frf = match method {
        "reduced" => {
            let red = test.reduced(&Default::default(), site)?;
            red.frf(&law, &test.drive, &test.sensor(site)?, mount, f)?
        }
        "full" => test.full(&law, site, mount, f)?,
        other => anyhow::bail!("--method for the leg must be `auto`, `reduced` or `full`, found `{other}`"),
    };
    let ends = match law.ends {
        EndConditions::Pinned => "pinned ends".to_string(),
        EndConditions::Elastic(e) => format!("elastic ends {} N/m, {} N m/rad", e.translational, e.rotational),
    };
    Ok((frf, format!("leg ({method}, {} DOF), {ends}, drive point anteromedial_midshaft", test.model.ndof())))
}

fn load_subject(name: &str) -> Result<Subject> {
    if name == "default" {
        return Ok(tibiafmu::subject::default_subject());
    }
    Subject::from_file(name.as_ref()).with_context(|| format!("subject file {name}"))
}

fn build(args: &ModelArgs, variant: Option<Variant>) -> Result<(Subject, BeamModel)> {
    let subject = load_subject(&args.subject)?;
    let options = ModelOptions {
        elements_per_segment: args.elements_per_segment,
        section: SectionOptions { torsion: args.torsion, shear: args.shear, ..Default::default() },
        ..Default::default()
    }
    .with_variant(variant);
    let model = BeamModel::build(&subject, options).context("building the beam model")?;
    Ok((subject, model))
}

/// Thomsen (1990) table 1, bundled so `--data thomsen1990` needs no file.
const THOMSEN1990: &str = include_str!("../examples/data/thomsen1990_measured.json");

fn load_data(path: &PathBuf) -> Result<FrequencyData> {
    if path.as_os_str() == "thomsen1990" {
        return FrequencyData::from_json(THOMSEN1990).context("bundled Thomsen (1990) table 1");
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    FrequencyData::from_json(&text).with_context(|| format!("measurement file {}", path.display()))
}

fn load_measurements(path: &PathBuf) -> Result<tibiafmu::estimation::Measurements> {
    use tibiafmu::estimation::Measurements;
    if path.as_os_str() == "thomsen1990" {
        return Ok(Measurements::from_json(THOMSEN1990)?);
    }
    Ok(Measurements::from_file(path)?)
}

fn run_calibration(subject: &Subject, model: &BeamModel, data: &PathBuf) -> Result<CalibrationResult> {
    let data = load_data(data)?;
    calibrate(model, &subject.materials, &data, &CalibrationOptions::default()).context("calibration")
}

/// Writes a file atomically: a temporary file beside it, then a rename.
fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
    let tmp = dir.join(format!(".{}.tmp{}", path.file_name().and_then(|n| n.to_str()).unwrap_or("out"), std::process::id()));
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display())).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

struct Run {
    csv: String,
    rows: usize,
    duration: f64,
    peaks: serde_json::Value,
}

/// Steps the reduced model through a load table, with first-order hold (exact for the table's
/// piecewise-linear interpolation) or zero-order hold. Numbers are written in full precision.
fn simulate(rm: ReducedModel, table: &LoadTable, step: f64, hold: HoldArg, equilibrium: bool) -> Result<Run> {
    let gauge_names: Vec<String> = rm.gauges.iter().map(|g| g.name.clone()).collect();
    let sensor_names: Vec<String> = rm.sensors.iter().map(|s| s.name.clone()).collect();
    let port_names: Vec<String> = rm.ports.iter().map(|p| p.name.clone()).collect();
    let mut sim = Simulation::new(rm)?;
    let (t0, t1) = (table.time[0], *table.time.last().unwrap());
    let n = ((t1 - t0) / step).round() as usize;
    let q = tibiafmu::rosette::QUANTITIES;
    let mut csv = String::from("t");
    for g in &gauge_names {
        for c in q {
            csv.push_str(&format!(",{g}.{c}"));
        }
    }
    for s in &sensor_names {
        for c in ["x", "y", "z"] {
            csv.push_str(&format!(",{s}.acceleration.{c}"));
        }
    }
    for p in &port_names {
        for q in ["displacement", "rotation"] {
            for c in ["x", "y", "z"] {
                csv.push_str(&format!(",{p}.{q}.{c}"));
            }
        }
    }
    csv.push('\n');
    let ni = table.names.len();
    let (mut u0, mut u1) = (vec![0.0; ni], vec![0.0; ni]);
    let mut out = Outputs::default();
    let mut ext = vec![[f64::INFINITY, f64::NEG_INFINITY]; gauge_names.len() * q.len()];
    if equilibrium {
        table.at(t0, &mut u0);
        sim.equilibrate(&u0);
    }
    for k in 0..=n {
        let t = t0 + k as f64 * step;
        table.at(t, &mut u0);
        sim.outputs(&u0, &mut out);
        csv.push_str(&format!("{t}"));
        for (gi, r) in out.gauges.iter().enumerate() {
            for (qi, v) in [r.axial, r.hoop, r.shear, r.principal_max, r.principal_min, r.shear_max].into_iter().enumerate() {
                let v = v * 1e6;
                let e = &mut ext[gi * q.len() + qi];
                e[0] = e[0].min(v);
                e[1] = e[1].max(v);
                csv.push_str(&format!(",{v}"));
            }
        }
        for a in &out.sensors {
            csv.push_str(&format!(",{},{},{}", a[0], a[1], a[2]));
        }
        for d in &out.interface {
            csv.push_str(&format!(",{d}"));
        }
        csv.push('\n');
        if k < n {
            match hold {
                HoldArg::First => {
                    table.at(t + step, &mut u1);
                    sim.step(step, Hold::First, &u0, Some(&u1))?;
                }
                HoldArg::Zero => sim.step(step, Hold::Zero, &u0, None)?,
            }
        }
    }
    let mut peaks = serde_json::Map::new();
    for (gi, g) in gauge_names.iter().enumerate() {
        let e = |qi: usize| ext[gi * q.len() + qi];
        peaks.insert(
            g.clone(),
            json!({"principal_max": e(3)[1], "principal_min": e(4)[0], "shear_max": e(5)[1],
                   "axial_max": e(0)[1], "axial_min": e(0)[0], "hoop_max": e(1)[1], "hoop_min": e(1)[0], "shear_strain_min": e(2)[0], "shear_strain_max": e(2)[1]}),
        );
    }
    Ok(Run { csv, rows: n + 1, duration: t1 - t0, peaks: serde_json::Value::Object(peaks) })
}

fn print_json(v: &serde_json::Value) {
    println!("{}", serde_json::to_string_pretty(v).expect("JSON values serialise"));
}

fn main() {
    // Die quietly like other Unix tools when stdout is a closed pipe (`| head`).
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Modes { model: args, count, variant, data } => {
            let (subject, model) = build(&args, variant)?;
            let values: MaterialValues = match &data {
                Some(d) => run_calibration(&subject, &model, d)?.values,
                None => subject.materials.values(),
            };
            let modal = free_free(&model, &values)?;
            let modes: Vec<_> = modal.modes.iter().take(count).collect();
            if args.json {
                let list: Vec<_> = modes
                    .iter()
                    .enumerate()
                    .map(|(i, m)| json!({"index": i + 1, "f_hz": m.f_hz, "type": m.label(), "energy_fractions": m.fractions}))
                    .collect();
                print_json(
                    &json!({"subject": subject.id, "variant": variant.map(|v| v.letter()), "dof": model.ndof(), "mass_kg": model.total_mass(&values), "modes": list}),
                );
            } else {
                println!("{}: {} DOF, mass {:.4} kg", subject.id, model.ndof(), model.total_mass(&values));
                println!("{:>3} {:>9} {:>6}   FML    FAP    T      L", "#", "f [Hz]", "type");
                for (i, m) in modes.iter().enumerate() {
                    let f = &m.fractions;
                    println!("{:>3} {:>9.1} {:>6}   {:.3}  {:.3}  {:.3}  {:.3}", i + 1, m.f_hz, m.label(), f.fml, f.fap, f.t, f.l);
                }
            }
        }
        Command::Calibrate { model: args, data } => {
            let (subject, model) = build(&args, None)?;
            let r = run_calibration(&subject, &model, &data)?;
            if args.json {
                print_json(&serde_json::to_value(&r)?);
            } else {
                println!("parameter   prior          prior sd       value          sd");
                for p in &r.parameters {
                    let sd = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4e}"));
                    println!("{:<10} {:<14.4e} {:<14} {:<14.4e} {}", p.name, p.prior, sd(p.prior_sd), p.value, sd(p.sd));
                }
                println!("\nmode    measured  sd     model     deviation");
                for m in &r.modes {
                    println!("{:<7} {:>8.0} {:>4.0} {:>9.1} {:>+8.2} %", m.label, m.measured_hz, m.sd_hz, m.model_hz, m.deviation_pct);
                }
                println!(
                    "\nRMS deviation {:.2} %, max |deviation| {:.2} %, {} iterations, S = {:.3}",
                    r.rms_deviation_pct, r.max_abs_deviation_pct, r.iterations, r.objective
                );
                println!("predicted (not fitted):");
                for p in &r.predicted {
                    println!("  {:<7} {:>8.1} Hz", p.label, p.model_hz);
                }
            }
        }
        Command::Reductions { model: args, data } => {
            let (subject, model) = build(&args, None)?;
            let values = match &data {
                Some(d) => run_calibration(&subject, &model, d)?.values,
                None => subject.materials.values(),
            };
            let g = [subject.materials.compact.g_over_e, subject.materials.cancellous.g_over_e];
            let rows = reductions::run(&model.sections, g, model.options, &values)?;
            if args.json {
                print_json(&json!({"subject": subject.id, "variants": rows}));
            } else {
                println!("variant  |change| range   per mode (FML-1 FAP-1 FML-2 FAP-2 FML-3 FAP-3) [%]");
                for r in &rows {
                    let per: Vec<String> = r.changes.iter().map(|c| format!("{:+6.2}", c.change_pct)).collect();
                    println!(
                        "({})  {:5.2}-{:5.2} %   {}   {}",
                        r.variant,
                        r.abs_change_range_pct[0],
                        r.abs_change_range_pct[1],
                        per.join(" "),
                        r.description
                    );
                }
            }
        }
        Command::Sections { model: args } => {
            let (subject, model) = build(&args, None)?;
            let rows: Vec<_> = model
                .sections
                .iter()
                .map(|s| {
                    let mat = |i: usize| {
                        s.materials[i].map(|m| {
                            let p = m.principal();
                            json!({"area_mm2": m.area * 1e6, "i22_mm4": p.i22 * 1e12, "i33_mm4": p.i33 * 1e12,
                                   "angle_deg": p.angle.to_degrees(), "torsion_constant_mm4": m.torsion_constant * 1e12,
                                   "k_over_j": if m.polar() > 0.0 { m.torsion_constant / m.polar() } else { 0.0 },
                                   "shear_coefficient": m.shear_coefficient, "shear_coefficients": m.shear_coefficients})
                        })
                    };
                    json!({"y_mm": s.y * 1e3, "compact": mat(0), "cancellous": mat(1), "marrow": mat(2)})
                })
                .collect();
            if args.json {
                print_json(&json!({"subject": subject.id, "stations": rows}));
            } else {
                println!("  y[mm]  A_c[mm²] A_ca[mm²] A_m[mm²]  I22_c   I33_c [mm⁴]  K/J_c  k_c   angle[°]");
                for s in &model.sections {
                    let c = s.materials[0].unwrap();
                    let p = c.principal();
                    let a = |i: usize| s.materials[i].map_or(0.0, |m| m.area * 1e6);
                    println!(
                        "{:7.1} {:8.1} {:8.1} {:8.1} {:8.0} {:8.0}  {:5.2}  {:5.3} {:6.1}",
                        s.y * 1e3,
                        a(0),
                        a(1),
                        a(2),
                        p.i22 * 1e12,
                        p.i33 * 1e12,
                        c.torsion_constant / c.polar(),
                        c.shear_coefficient,
                        p.angle.to_degrees()
                    );
                }
            }
        }
        Command::Reduce { model: args, reduction, solid, output } => {
            let (subject, model) = build(&args, None)?;
            let mut settings = reduction_settings(&args, &reduction, &subject, &model)?;
            solid.apply(&mut settings)?;
            let (rm, report) = reduce_body(&subject, &settings)?;
            if let Some(path) = &output {
                write_atomic(path, rm.to_json().as_bytes())?;
                eprintln!("wrote {} ({} modes)", path.display(), rm.n_modes());
            }
            // free-free elastic modes of the full model (beam or solid FE) vs the reduced one
            let values = tibiafmu::material::MaterialValues::from_vec(settings.materials);
            let cutoff = match settings.modes {
                ModeSpec::CutoffHz(f) => Some(f),
                ModeSpec::Count(_) => None,
            };
            let reduced: Vec<_> = rm.modes.iter().filter(|m| !m.rigid).collect();
            let full: Vec<(String, f64)> = match &settings.solid {
                Some(sol) => {
                    tibiafmu::reduction::free_free(&subject, sol, &values, reduced.len()).context("free-free modes of the full solid")?
                }
                None => free_free(&model, &values)?.modes.iter().map(|m| (m.label(), m.f_hz)).collect(),
            };
            let rows: Vec<_> = reduced
                .iter()
                .zip(&full)
                .filter(|(_, f)| cutoff.is_none_or(|c| f.1 <= c))
                .enumerate()
                .map(|(i, (r, f))| json!({"index": i + 1, "type": f.0, "full_hz": f.1, "reduced_hz": r.f_hz, "error_pct": 100.0 * (r.f_hz / f.1 - 1.0)}))
                .collect();
            let summary = json!({
                "subject": rm.subject_id, "content_hash": rm.content_hash,
                "rigid_body_modes": rm.modes.iter().filter(|m| m.rigid).count(),
                "cutoff_hz": cutoff, "fixed_interface_modes": rm.fixed_interface_hz.len(),
                "modal_coordinates": rm.n_modes(), "mass_properties": rm.mass_properties, "modes": rows,
                "solid_reduction": report,
            });
            if args.json {
                print_json(&summary);
            } else {
                println!(
                    "{}: {} modal coordinates ({} constraint + {} fixed-interface modes, orthonormalised: 6 rigid-body), mass {:.4} kg",
                    rm.subject_id,
                    rm.n_modes(),
                    6 * rm.ports.len(),
                    rm.fixed_interface_hz.len(),
                    rm.mass_properties.mass
                );
                println!("{:>3} {:>6} {:>10} {:>10} {:>9}", "#", "type", "full [Hz]", "reduced", "error");
                for r in summary["modes"].as_array().unwrap() {
                    println!(
                        "{:>3} {:>6} {:>10.1} {:>10.1} {:>+8.3} %",
                        r["index"].as_u64().unwrap(),
                        r["type"].as_str().unwrap(),
                        r["full_hz"].as_f64().unwrap(),
                        r["reduced_hz"].as_f64().unwrap(),
                        r["error_pct"].as_f64().unwrap()
                    );
                }
            }
        }
        Command::Simulate { model: args, reduction, solid, reduced, loads, frame, step, hold, start_in_equilibrium, output } => {
            let rm = match &reduced {
                Some(p) => ReducedModel::from_json(&std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?)
                    .with_context(|| format!("reduced model {}", p.display()))?,
                None => {
                    let (subject, model) = build(&args, None)?;
                    let mut settings = reduction_settings(&args, &reduction, &subject, &model)?;
                    solid.apply(&mut settings)?;
                    reduce_body(&subject, &settings)?.0
                }
            };
            let table = LoadTable::from_file(&loads, frame, &rm.inputs).with_context(|| format!("load table {}", loads.display()))?;
            if !(step.is_finite() && step > 0.0) {
                anyhow::bail!("--step must be a positive number of seconds, found {step}");
            }
            let run = simulate(rm, &table, step, hold, start_in_equilibrium)?;
            if let Some(path) = &output {
                write_atomic(path, run.csv.as_bytes())?;
                eprintln!("wrote {} ({} rows)", path.display(), run.rows);
            }
            if args.json {
                print_json(&json!({"step_s": step, "steps": run.rows - 1, "gauges": run.peaks}));
            } else {
                println!("peak strains over {:.3} s at h = {step} s [microstrain]:", run.duration);
                for (name, p) in run.peaks.as_object().unwrap() {
                    println!(
                        "  {name:<28} principal max {:>8.1}  principal min {:>8.1}  max shear {:>8.1}  axial [{:>8.1}, {:>8.1}]",
                        p["principal_max"].as_f64().unwrap(),
                        p["principal_min"].as_f64().unwrap(),
                        p["shear_max"].as_f64().unwrap(),
                        p["axial_min"].as_f64().unwrap(),
                        p["axial_max"].as_f64().unwrap()
                    );
                }
            }
        }
        Command::SolidMesh { model: args, mesh_level, output } => {
            if mesh_level > 2 {
                anyhow::bail!("--mesh-level must be 0, 1 or 2, found {mesh_level}");
            }
            let subject = load_subject(&args.subject)?;
            let options = tibiafmu::solid::LoftOptions::level(mesh_level);
            let lofted = tibiafmu::solid::loft(&subject, &options).context("lofting the solid mesh")?;
            write_atomic(&output, tibiafmu::solid::write_gmsh22(&lofted.mesh).as_bytes())?;
            let m = &lofted.mesh;
            let summary = json!({
                "mesh": output.display().to_string(), "nodes": m.nodes.len(), "dof": 3 * m.nodes.len(), "tets": m.tets.len(),
                "element_sets": m.element_sets, "node_sets": m.node_sets.iter().map(|(n, v)| json!({"name": n, "nodes": v.len()})).collect::<Vec<_>>(),
                "volume_m3": m.volume(), "marrow_volume_m3": lofted.marrow.iter().map(|s| s.volume).sum::<f64>(), "options": options,
            });
            if args.json {
                print_json(&summary);
            } else {
                println!("wrote {} ({} nodes, {} tets)", output.display(), m.nodes.len(), m.tets.len());
            }
        }
        Command::Package { model: args, solid, leg_mesh, leg_training_step, leg_tolerance, output, library, .. }
            if solid.body == BodyKind::Leg =>
        {
            let subject = load_subject(&args.subject)?;
            let d: Vec<usize> = leg_mesh
                .split(',')
                .map(|x| x.trim().parse())
                .collect::<Result<_, _>>()
                .context("--leg-mesh must be STATIONS,AROUND,LAYERS")?;
            let [stations, around, layers] = d[..] else {
                anyhow::bail!("--leg-mesh must be three numbers STATIONS,AROUND,LAYERS, found `{leg_mesh}`")
            };
            if !(leg_training_step.is_finite() && leg_training_step > 0.0) {
                anyhow::bail!("--leg-training-step must be a positive number of Hz, found {leg_training_step}");
            }
            if !(leg_tolerance.is_finite() && leg_tolerance > 0.0 && leg_tolerance < 1.0) {
                anyhow::bail!("--leg-tolerance must lie in (0, 1), found {leg_tolerance}");
            }
            let settings = tibiafmu::leg::ReductionSettings {
                frequencies: (0..=(1200.0 / leg_training_step) as usize).map(|i| leg_training_step * i as f64).collect(),
                tolerance: leg_tolerance,
            };
            let density = tibiafmu::leg::MeshDensity { stations, around, layers };
            let res = tibiafmu::leg::LegResource::build(&subject, density, &settings).context("building the leg model")?;
            let library = match library {
                Some(l) => l,
                None => tibiafmu::fmi::find_library()?,
            };
            let md =
                tibiafmu::fmi::package(&res.to_json(), &library, &output).with_context(|| format!("packaging {}", output.display()))?;
            let count = |c: model_description::Causality| md.variables.iter().filter(|v| v.causality == c).count();
            let summary = json!({
                "fmu": output.display().to_string(), "guid": md.guid, "model_identifier": md.model_identifier, "model": "leg",
                "reduced_coordinates": res.size, "inputs": count(model_description::Causality::Input),
                "outputs": count(model_description::Causality::Output), "parameters": count(model_description::Causality::Parameter),
            });
            if args.json {
                print_json(&summary);
            } else {
                println!(
                    "wrote {} (leg, GUID {}, {} inputs, {} outputs, {} parameters, {} reduced coordinates)",
                    output.display(),
                    md.guid,
                    summary["inputs"],
                    summary["outputs"],
                    summary["parameters"],
                    res.size
                );
            }
        }
        Command::Package { model: args, reduction, solid, output, library, .. } => {
            let (subject, model) = build(&args, None)?;
            let mut settings = reduction_settings(&args, &reduction, &subject, &model)?;
            solid.apply(&mut settings)?;
            let (rm, report) = reduce_body(&subject, &settings)?;
            let library = match library {
                Some(l) => l,
                None => tibiafmu::fmi::find_library()?,
            };
            let md = tibiafmu::fmi::package(&rm.to_json(), &library, &output).with_context(|| format!("packaging {}", output.display()))?;
            let count = |c: model_description::Causality| md.variables.iter().filter(|v| v.causality == c).count();
            let summary = json!({
                "fmu": output.display().to_string(), "guid": md.guid, "model_identifier": md.model_identifier,
                "modal_coordinates": rm.n_modes(), "inputs": count(model_description::Causality::Input),
                "outputs": count(model_description::Causality::Output), "parameters": count(model_description::Causality::Parameter),
                "solid_reduction": report,
            });
            if args.json {
                print_json(&summary);
            } else {
                println!(
                    "wrote {} (GUID {}, {} inputs, {} outputs, {} modal coordinates)",
                    output.display(),
                    md.guid,
                    summary["inputs"],
                    summary["outputs"],
                    rm.n_modes()
                );
            }
        }
        Command::Cosim { fmu, loads, frame, step, output, gauge, plot, json: as_json } => {
            if !(step.is_finite() && step > 0.0) {
                anyhow::bail!("--step must be a positive number of seconds, found {step}");
            }
            let loaded = tibiafmu::fmi::LoadedFmu::open(&fmu).with_context(|| format!("loading {}", fmu.display()))?;
            let inputs: Vec<String> =
                loaded.md.variables.iter().filter(|v| v.causality == model_description::Causality::Input).map(|v| v.name.clone()).collect();
            let table = LoadTable::from_file(&loads, frame, &inputs).with_context(|| format!("load table {}", loads.display()))?;
            let run = tibiafmu::fmi::simulate(&loaded, &table, step).context("co-simulation")?;
            if let Some(path) = &output {
                let mut csv = run.names.join(",");
                csv.push('\n');
                for r in &run.rows {
                    csv.push_str(&r.iter().map(|v| format!("{v:.9e}")).collect::<Vec<_>>().join(","));
                    csv.push('\n');
                }
                write_atomic(path, csv.as_bytes())?;
                eprintln!("wrote {} ({} rows)", path.display(), run.rows.len());
            }
            let col = |q: &str| {
                run.names.iter().position(|n| n == &format!("{gauge}.{q}")).ok_or_else(|| anyhow::anyhow!("the FMU has no gauge `{gauge}`"))
            };
            let (a, b, c) = (col("principal_max")?, col("principal_min")?, col("shear_max")?);
            let max = |i: usize| run.rows.iter().map(|r| r[i]).fold(f64::NEG_INFINITY, f64::max);
            let min = |i: usize| run.rows.iter().map(|r| r[i]).fold(f64::INFINITY, f64::min);
            let peaks = json!({"principal_max": max(a), "principal_min": min(b), "shear_max": max(c)});
            if let Some(p) = &plot {
                let t: Vec<f64> = run.rows.iter().map(|r| r[0]).collect();
                let series: Vec<(String, Vec<f64>)> = [(a, "max principal"), (b, "min principal"), (c, "max shear")]
                    .iter()
                    .map(|(i, n)| (n.to_string(), run.rows.iter().map(|r| r[*i]).collect()))
                    .collect();
                tibiafmu::report::strains_svg(
                    p,
                    &format!("{gauge} strains through the FMU ({})", loads.file_name().and_then(|n| n.to_str()).unwrap_or("loads")),
                    &t,
                    &series,
                )
                .map_err(|e| anyhow::anyhow!("plot {}: {e}", p.display()))?;
                eprintln!("wrote {}", p.display());
            }
            let seed = json!({"principal_max": 305.0, "principal_min": -645.0, "shear_max": 948.0});
            if as_json {
                print_json(
                    &json!({"fmu": fmu.display().to_string(), "steps": run.rows.len() - 1, "step_s": step, "gauge": gauge, "peaks_microstrain": peaks, "seed002_table3_simulation": seed}),
                );
            } else {
                println!("{gauge}, peaks over the run [microstrain]      this FMU   seed 002 table 3 (simulation / in vivo range)");
                println!("  max principal strain                        {:>8.1}   305 / 394-840", peaks["principal_max"].as_f64().unwrap());
                println!(
                    "  min principal strain                        {:>8.1}   -645 / -434 to -672",
                    peaks["principal_min"].as_f64().unwrap()
                );
                println!("  max shear strain                            {:>8.1}   948 / 829-1183", peaks["shear_max"].as_f64().unwrap());
            }
        }
        Command::Frf { model: args, which, run, points, method, supports, sensor_mount, sensor, mesh, png } => {
            if which != "tibia" && which != "leg" {
                anyhow::bail!("--model must be `tibia` or `leg`, found `{which}`");
            }
            if !(1..=8).contains(&run) {
                anyhow::bail!("seed 001 has runs 1-8, not {run}");
            }
            if !tibiafmu::viscoelastic::tibia_only(run) && which == "tibia" {
                anyhow::bail!("run {run} is a leg run (flesh, fibula, interosseous ligament); use --model leg");
            }
            if points < 2 {
                anyhow::bail!("--points must be at least 2");
            }
            let mount = match sensor_mount.as_deref() {
                Some(&[mass, stiffness, damping]) => {
                    let m = tibiafmu::viscoelastic::SensorMount { mass, stiffness, damping };
                    m.validate().map_err(|e| anyhow::anyhow!("--sensor-mount: {e}"))?;
                    Some(m)
                }
                Some(v) => anyhow::bail!("--sensor-mount needs MASS,STIFFNESS,DAMPING, got {} values", v.len()),
                None => None,
            };
            let site = match sensor.as_str() {
                "bone" => tibiafmu::leg::SensorSite::Bone,
                "skin" => tibiafmu::leg::SensorSite::Skin,
                other => anyhow::bail!("--sensor must be `bone` or `skin`, found `{other}`"),
            };
            let density = match mesh[..] {
                [stations, around, layers] => tibiafmu::leg::MeshDensity { stations, around, layers },
                _ => anyhow::bail!("--mesh needs STATIONS,AROUND,LAYERS, got {} values", mesh.len()),
            };
            let supports = parse_supports(&supports)?;
            let f = tibiafmu::viscoelastic::sweep(1000.0, points);
            let one = |run: usize| -> Result<(tibiafmu::viscoelastic::Frf, String)> {
                if tibiafmu::viscoelastic::tibia_only(run) {
                    tibia_run_frf(&args, run, &method, supports, mount.as_ref(), &f)
                } else {
                    leg_run_frf(&args, run, &method, supports, site, mount.as_ref(), density, &f)
                }
            };
            let (frf, what) = one(run)?;
            if let Some(path) = &png {
                let mut all = Vec::new();
                for r in 1..=8 {
                    all.push((format!("run {r}"), if r == run { frf.clone() } else { one(r)?.0 }));
                }
                tibiafmu::report::frf_grid_png(path, "Seed 001 runs 1-8: drive-point accelerance [m/s2/N] vs frequency [Hz]", &all)
                    .map_err(anyhow::Error::msg)?;
            }
            if args.json {
                print_json(
                    &json!({"run": run, "model": what, "f_hz": frf.f_hz, "accelerance": frf.accelerance, "peaks": frf.peaks, "unit": "m/s2 per N"}),
                );
            } else {
                println!("seed 001 run {run}: {what}");
                for p in &frf.peaks {
                    println!("  peak {:>7.1} Hz  {:>10.3} m/s2/N", p.f_hz, p.amplitude);
                }
            }
        }
        Command::Diagnose { model: args, which, data, run, leg_mesh, effects, report } => {
            use tibiafmu::diagnosis::{self, tibia_model::TibiaModel};
            let measurements = load_measurements(&data)?;
            let effects = diagnosis::select_effects(effects.as_deref())?;
            let started = std::time::Instant::now();
            let (subject, d) = match which.as_str() {
                "tibia" => {
                    let (subject, model) = build(&args, None)?;
                    let tibia = TibiaModel::new(&subject, model.sections.clone(), args.elements_per_segment);
                    let problem = diagnosis::Problem { model: &tibia, subject: &subject, base: Default::default() };
                    let d = diagnosis::diagnose(&problem, &measurements, &effects, &Default::default())?;
                    (subject, d)
                }
                "leg" => {
                    use diagnosis::leg;
                    let subject = load_subject(&args.subject)?;
                    if !(4..=8).contains(&run) {
                        anyhow::bail!("--run {run}: the leg runs of seed 001 are 4-8");
                    }
                    let density = match leg_mesh[..] {
                        [stations, around, layers] if stations >= 3 && around >= 3 && layers >= 1 => {
                            tibiafmu::leg::MeshDensity { stations, around, layers }
                        }
                        _ => anyhow::bail!("--leg-mesh needs STATIONS,AROUND,LAYERS (at least 3,3,1), got {leg_mesh:?}"),
                    };
                    let law = tibiafmu::viscoelastic::seed_run(run).map_err(|e| anyhow::anyhow!(e))?;
                    let problem = leg::LegProblem::new(&subject, law, density)?;
                    let finer = leg::LegProblem::new(&subject, law, leg::finer(density))?;
                    let d = leg::diagnose(&problem, &finer, &subject, &measurements, &effects, &Default::default())?;
                    (subject, d)
                }
                other => {
                    anyhow::bail!("--model {other}: diagnosable models are `tibia` and `leg` (the solid twin is not in the effect library)")
                }
            };
            let seconds = started.elapsed().as_secs_f64();
            if let Some(dir) = &report {
                diagnosis::report::write(dir, &subject.id, &d)
                    .map_err(|e| anyhow::anyhow!("writing the report into {}: {e}", dir.display()))?;
            }
            if args.json {
                let mut v = serde_json::to_value(&d)?;
                v["wall_time_s"] = json!(seconds);
                print_json(&v);
            } else {
                print!("{}", diagnosis::report::summary(&d));
                println!("({} candidates in {seconds:.1} s)", d.which.ranking.len());
            }
        }
        Command::DiagnoseBench { model: args, replicates, noise, seed, effects, data } => {
            use tibiafmu::diagnosis::bench;
            let (subject, model) = build(&args, None)?;
            let started = std::time::Instant::now();
            if replicates == 0 {
                anyhow::bail!("--replicates must be at least 1");
            }
            if let Some(n) = noise.iter().find(|n| !(n.is_finite() && **n > 0.0)) {
                anyhow::bail!("--noise levels must be positive multiples of the seed's sd, found {n}");
            }
            let effects = tibiafmu::diagnosis::select_effects(effects.as_deref())?;
            let settings = bench::BenchSettings { replicates, noise_levels: noise, seed, effects, data, ..bench::BenchSettings::default() };
            let reports = bench::run(&subject, &model.sections, &settings)?;
            let seconds = started.elapsed().as_secs_f64();
            if args.json {
                print_json(&json!({"reports": reports, "wall_time_s": seconds}));
            } else {
                for r in &reports {
                    print!("{}", bench::summary(r));
                }
                println!("({seconds:.1} s)");
            }
        }
        Command::Subject { default, check } => {
            if default {
                println!("{}", tibiafmu::subject::default_subject().to_json());
            } else if let Some(path) = check {
                let s = Subject::from_file(&path).with_context(|| format!("subject file {}", path.display()))?;
                eprintln!(
                    "{}: valid, {} stations over {:.1} mm, {} gauges, {} accelerometers",
                    s.id,
                    s.stations.len(),
                    s.length() * 1e3,
                    s.gauges.len(),
                    s.accelerometers.len()
                );
            } else {
                anyhow::bail!("give --default or --check FILE");
            }
        }
    }
    Ok(())
}

//! The `tibiafmu` command line: glue between files, the core library and the user, one file
//! per command. With `--json` a command prints exactly one JSON document on stdout; human text
//! goes to stdout without it, progress and "wrote ..." lines to stderr.

mod calibrate;
mod cosim;
mod diagnose;
mod diagnose_bench;
mod frf;
mod modes;
mod output;
mod package;
mod reduce;
mod reductions;
mod sections;
mod simulate;
mod solid_mesh;
mod subject;

use std::path::Path;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};

use tibiafmu::beam::{BeamModel, ModelOptions, Variant};
use tibiafmu::estimation::{calibrate, CalibrationOptions, CalibrationResult, Measurements};
use tibiafmu::section::{SectionOptions, ShearMethod, TorsionMethod};
use tibiafmu::subject::Subject;

#[derive(Parser)]
#[command(
    name = "tibiafmu",
    version,
    about = "Per-subject flexible human tibia: beam FE from section contours, free-free modes, Bayesian calibration"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The subject and how its beam is built; every command that builds a model takes these.
#[derive(Args, Clone)]
pub struct ModelArgs {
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
    Modes(modes::Modes),
    /// Bayesian calibration of E1, E2, rho1, rho2, rho3 against measured frequencies.
    Calibrate(calibrate::Calibrate),
    /// Effect of the seed's model reductions (a)-(g) on the six lowest flexural frequencies.
    Reductions(reductions::Reductions),
    /// Section properties per station and material.
    Sections(sections::Sections),
    /// Craig–Bampton reduced flexible tibia; writes the reduced model file (the FMU's resource).
    Reduce(reduce::Reduce),
    /// Time-domain response to a joint-load table, in process (no FMU): gauge strains and
    /// sensor accelerations.
    Simulate(simulate::Simulate),
    /// Loft the subject's solid (tetrahedral) twin from its section contours and write it as
    /// Gmsh MSH 2.2 (element sets cortical/cancellous, node sets knee/ankle).
    SolidMesh(solid_mesh::SolidMesh),
    /// Package the subject's reduced tibia as an FMI 2.0 Co-Simulation FMU.
    Package(package::Package),
    /// Run an FMU through the FMI 2.0 C ABI (libloading driver) on a joint-load table.
    Cosim(cosim::Cosim),
    /// Accelerance for a run of seed 001: runs 1-3 the tibia alone on pinned ends, runs 4-8
    /// the viscoelastic leg (fibula, flesh, interosseous ligament, end supports).
    Frf(frf::Frf),
    /// Sim-to-real gap diagnosis: where the model disagrees with measurements, which effect of
    /// the library explains it (ranked by Bayesian evidence), how far the gap shrinks on
    /// held-out data.
    Diagnose(diagnose::Diagnose),
    /// Proof on withheld effects: synthetic data from a richer truth (each effect switched on
    /// in turn, finer mesh, noise), diagnosed with the effect withheld, scored.
    DiagnoseBench(diagnose_bench::DiagnoseBench),
    /// Write the embedded default subject, or check a subject file.
    Subject(subject::SubjectCommand),
}

/// Runs one command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Modes(c) => c.run(),
        Command::Calibrate(c) => c.run(),
        Command::Reductions(c) => c.run(),
        Command::Sections(c) => c.run(),
        Command::Reduce(c) => c.run(),
        Command::Simulate(c) => c.run(),
        Command::SolidMesh(c) => c.run(),
        Command::Package(c) => c.run(),
        Command::Cosim(c) => c.run(),
        Command::Frf(c) => c.run(),
        Command::Diagnose(c) => c.run(),
        Command::DiagnoseBench(c) => c.run(),
        Command::Subject(c) => c.run(),
    }
}

impl ModelArgs {
    /// The subject file read, `None` for the embedded default.
    fn subject_file(&self) -> Option<&Path> {
        (self.subject != "default").then(|| Path::new(&self.subject))
    }
}

/// `default` or a subject file.
fn load_subject(name: &str) -> Result<Subject> {
    if name == "default" {
        return Ok(tibiafmu::subject::default_subject());
    }
    Subject::from_file(name.as_ref()).with_context(|| format!("subject file {name}"))
}

/// The subject and its beam model, as the model arguments say.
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

/// The subject's materials calibrated against a measurement file (or `thomsen1990`).
fn run_calibration(subject: &Subject, model: &BeamModel, data: &Path) -> Result<CalibrationResult> {
    let data = Measurements::load(data)?;
    let r = calibrate(model, &subject.materials, &data, &CalibrationOptions::default()).context("calibration")?;
    // a fit that did not converge is still reported (and its JSON says so), with a warning
    for w in &r.warnings {
        eprintln!("warning: calibration {w}");
    }
    Ok(r)
}

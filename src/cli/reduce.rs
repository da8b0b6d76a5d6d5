//! `tibiafmu reduce`: the Craig–Bampton reduced model file (the FMU's resource), checked
//! against the full FE; also the reduction arguments `simulate` and `package` share.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use super::output::{print_json, refuse_overwriting, write_atomic};

use super::{build, run_calibration, ModelArgs};
use tibiafmu::beam::free_free;
use tibiafmu::beam::BeamModel;
use tibiafmu::reduction::{ModeSpec, ReducedModel, ReductionSettings};
use tibiafmu::subject::Subject;

#[derive(Args)]
pub struct Reduce {
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    reduction: ReductionArgs,
    #[command(flatten)]
    solid: SolidArgs,
    /// Where to write the reduced model (JSON).
    #[arg(short = 'o', long)]
    output: Option<PathBuf>,
}

impl Reduce {
    pub fn run(self) -> Result<()> {
        let Reduce { model: args, reduction, solid, output } = self;
        refuse_overwriting(&[("-o", output.as_deref())], &model_inputs(&args, &reduction, &solid))?;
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
        Ok(())
    }
}

/// Which body to reduce: the beam, or the subject's lofted solid (tetrahedral) twin.
#[derive(Args, Clone)]
pub(super) struct SolidArgs {
    /// `tibia` (Timoshenko beam), `solid` (lofted tetrahedral twin, or `--mesh`, sparse
    /// Craig–Bampton) or, for `package`, `leg` (seed 001's viscoelastic leg on elastic supports, parameters the B
    /// values and the supports).
    #[arg(long = "model", value_enum, default_value_t = BodyKind::Tibia)]
    pub(super) body: BodyKind,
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
pub(super) enum BodyKind {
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
    pub(super) fn apply(&self, s: &mut ReductionSettings) -> Result<()> {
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
            // the solid takes joint loads only (its point-load spread is not built)
            s.muscles.clear();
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
pub(super) fn reduce_body(
    subject: &Subject,
    settings: &ReductionSettings,
) -> Result<(ReducedModel, Option<tibiafmu::reduction::ReductionReport>)> {
    let what = if settings.solid.is_some() { "reducing the solid model" } else { "reducing the model" };
    tibiafmu::reduction::reduce_reporting(subject, settings, true).context(what)
}

#[derive(Args, Clone)]
pub(super) struct ReductionArgs {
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
    /// Leave out the 42 gait2392 muscle ports (`muscle.<muscle>.<point>.force.x|y|z`): the
    /// beam then has the 12 joint-load inputs only (as it has for a left tibia: the table is of
    /// a right one).
    #[arg(long)]
    no_muscles: bool,
}

/// The files the model, reduction and solid arguments read (for [`refuse_overwriting`]).
pub(super) fn model_inputs<'a>(args: &'a ModelArgs, r: &'a ReductionArgs, s: &'a SolidArgs) -> Vec<(&'static str, Option<&'a Path>)> {
    vec![("--subject", args.subject_file()), ("--data", r.data.as_deref()), ("--mesh", s.mesh.as_deref())]
}

pub(super) fn reduction_settings(args: &ModelArgs, r: &ReductionArgs, subject: &Subject, model: &BeamModel) -> Result<ReductionSettings> {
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
    // the gait2392 muscle table is of a right tibia: a left subject gets the joint loads only
    // (as with --no-muscles) rather than an error, since it asked for no muscles by name
    if !r.no_muscles && subject.side == tibiafmu::subject::Side::Right {
        s.muscles = tibiafmu::subject::muscle_ports(subject).map_err(anyhow::Error::msg)?;
    } else if !r.no_muscles {
        eprintln!("note: a left tibia gets no muscle ports (the gait2392 muscle table is of a right one; mirror the subject to add them)");
    }
    Ok(s)
}

//! `tibiafmu package`: the subject's reduced tibia (beam or solid) or seed 001's leg as an
//! FMI 2.0 Co-Simulation FMU.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use super::output::{print_json, refuse_overwriting};
use super::reduce::{model_inputs, reduce_body, reduction_settings, BodyKind, ReductionArgs, SolidArgs};
use super::{build, load_subject, ModelArgs};

#[derive(Args)]
pub struct Package {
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
}

impl Package {
    pub fn run(self) -> Result<()> {
        self.refuse_overwriting_inputs()?;
        if self.solid.body == BodyKind::Leg {
            return self.leg();
        }
        let Package { model: args, reduction, solid, output, library, .. } = self;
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
        Ok(())
    }

    /// Seed 001's viscoelastic leg on elastic supports: the reduced leg as the resource.
    fn leg(self) -> Result<()> {
        let Package { model: args, leg_mesh, leg_training_step, leg_tolerance, output, library, .. } = self;
        let subject = load_subject(&args.subject)?;
        let d: Vec<usize> =
            leg_mesh.split(',').map(|x| x.trim().parse()).collect::<Result<_, _>>().context("--leg-mesh must be STATIONS,AROUND,LAYERS")?;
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
        let md = tibiafmu::fmi::package(&res.to_json(), &library, &output).with_context(|| format!("packaging {}", output.display()))?;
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
        Ok(())
    }
}

impl Package {
    /// The .fmu must not replace the subject, the measurements, the mesh or the library
    /// (given, or the one found beside the executable).
    fn refuse_overwriting_inputs(&self) -> Result<()> {
        let found = match &self.library {
            Some(_) => None,
            None => tibiafmu::fmi::find_library().ok(),
        };
        let mut inputs = model_inputs(&self.model, &self.reduction, &self.solid);
        inputs.push(("--library", self.library.as_deref().or(found.as_deref())));
        refuse_overwriting(&[("-o", Some(self.output.as_path()))], &inputs)
    }
}

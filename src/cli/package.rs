//! `tibiafmu package`: the subject's reduced tibia (beam or solid) or seed 001's leg as an
//! FMI 2.0 Co-Simulation FMU.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use super::output::{print_json, refuse_overwriting};
use super::reduce::{model_inputs, reduce_body, reduction_settings, BodyKind, ReductionArgs, SolidArgs};
use super::{build, load_subject, ModelArgs};
use tibiafmu::fmi::{Platform, PlatformLibrary, GLIBC_BASELINE};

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
    /// A prebuilt FMU library, `[PLATFORM=]PATH` with PLATFORM linux64 (the default), win64
    /// or darwin64; repeat for several platforms. Each is checked by its file type (ELF / PE /
    /// Mach-O, 64-bit, the platform's machine, a shared library). linux64 defaults to the
    /// portable build's library, else libtibiafmu_fmu.so beside this executable, or
    /// TIBIAFMU_FMU_LIBRARY.
    #[arg(long = "library", value_name = "[PLATFORM=]PATH")]
    libraries: Vec<String>,
}

/// The `--library` arguments as platform libraries, linux64 found when not given.
fn platform_libraries(given: &[String]) -> Result<Vec<PlatformLibrary>> {
    let mut out = Vec::new();
    for g in given {
        // `PLATFORM=PATH` when what precedes `=` is a word (a path keeps its separators)
        let named = g.split_once('=').is_some_and(|(p, _)| !p.is_empty() && p.chars().all(|c| c.is_ascii_alphanumeric()));
        out.push(if named {
            g.parse::<PlatformLibrary>().map_err(|e| anyhow::anyhow!("--library {e}"))?
        } else {
            PlatformLibrary { platform: Platform::Linux64, path: PathBuf::from(g) }
        });
    }
    if !out.iter().any(|l| l.platform == Platform::Linux64) {
        out.push(PlatformLibrary { platform: Platform::Linux64, path: tibiafmu::fmi::find_library()? });
    }
    // refuse a wrong file before the reduction, not after (the packager checks again)
    for (i, l) in out.iter().enumerate() {
        let fail = |reason: String| anyhow::anyhow!("--library {}={}: {reason}", l.platform, l.path.display());
        if out[..i].iter().any(|o| o.platform == l.platform) {
            return Err(fail(format!("a second library for {}: give one per platform", l.platform)));
        }
        let bytes = std::fs::read(&l.path).map_err(|e| fail(e.to_string()))?;
        tibiafmu::fmi::check_library(l.platform, &bytes).map_err(fail)?;
    }
    Ok(out)
}

/// Packages a resource with the `--library` libraries; warns when the Linux library needs a
/// glibc newer than the baseline. Returns what was written and the summary's `libraries`.
fn write_fmu(resource: &str, libraries: &[PlatformLibrary], output: &Path) -> Result<(tibiafmu::fmi::Packaged, serde_json::Value)> {
    let packaged = tibiafmu::fmi::package_for(resource, libraries, output).with_context(|| format!("packaging {}", output.display()))?;
    let (bm, bn) = GLIBC_BASELINE;
    let mut rows = Vec::new();
    for (platform, facts) in &packaged.libraries {
        if let Some((m, n)) = facts.glibc.filter(|&v| v > GLIBC_BASELINE) {
            eprintln!(
                "warning: the {platform} library needs glibc {m}.{n} (newer than {bm}.{bn}): the FMU will not load on older Linux \
                 distributions (RHEL/Rocky 8, Ubuntu 20.04); build the portable library with fmu/build-portable-linux.sh"
            );
        }
        rows.push(json!({
            "platform": platform.folder(), "entry": platform.entry(&packaged.model_description.model_identifier),
            "architectures": facts.architectures, "glibc": facts.glibc.map(|(m, n)| format!("{m}.{n}")),
        }));
    }
    Ok((packaged, serde_json::Value::Array(rows)))
}

impl Package {
    pub fn run(self) -> Result<()> {
        self.refuse_overwriting_inputs()?;
        if self.solid.body == BodyKind::Leg {
            return self.leg();
        }
        let Package { model: args, reduction, solid, output, libraries, .. } = self;
        let libraries = platform_libraries(&libraries)?;
        let (subject, model) = build(&args, None)?;
        let mut settings = reduction_settings(&args, &reduction, &subject, &model)?;
        solid.apply(&mut settings)?;
        let (rm, report) = reduce_body(&subject, &settings)?;
        let (packaged, libs) = write_fmu(&rm.to_json(), &libraries, &output)?;
        let md = &packaged.model_description;
        let count = |c: model_description::Causality| md.variables.iter().filter(|v| v.causality == c).count();
        let summary = json!({
            "fmu": output.display().to_string(), "guid": md.guid, "model_identifier": md.model_identifier,
            "modal_coordinates": rm.n_modes(), "inputs": count(model_description::Causality::Input),
            "outputs": count(model_description::Causality::Output), "parameters": count(model_description::Causality::Parameter),
            "solid_reduction": report, "libraries": libs,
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
        let Package { model: args, leg_mesh, leg_training_step, leg_tolerance, output, libraries, .. } = self;
        let libraries = platform_libraries(&libraries)?;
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
        let (packaged, libs) = write_fmu(&res.to_json(), &libraries, &output)?;
        let md = &packaged.model_description;
        let count = |c: model_description::Causality| md.variables.iter().filter(|v| v.causality == c).count();
        let summary = json!({
            "fmu": output.display().to_string(), "guid": md.guid, "model_identifier": md.model_identifier, "model": "leg",
            "reduced_coordinates": res.size, "inputs": count(model_description::Causality::Input),
            "outputs": count(model_description::Causality::Output), "parameters": count(model_description::Causality::Parameter),
            "libraries": libs,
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
        // a library list that does not check out fails later, before anything is written
        let libraries = platform_libraries(&self.libraries).unwrap_or_default();
        let mut inputs = model_inputs(&self.model, &self.reduction, &self.solid);
        inputs.extend(libraries.iter().map(|l| ("--library", Some(l.path.as_path()))));
        refuse_overwriting(&[("-o", Some(self.output.as_path()))], &inputs)
    }
}

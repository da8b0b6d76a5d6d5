//! `tibiafmu diagnose`: the sim-to-real gap diagnosis of a measurement file.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use serde_json::json;

use super::output::{print_json, refuse_overwriting};
use super::{build, load_subject, ModelArgs};
use tibiafmu::estimation::Measurements;

#[derive(Args)]
pub struct Diagnose {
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
}

impl Diagnose {
    pub fn run(self) -> Result<()> {
        let Diagnose { model: args, which, data, run, leg_mesh, effects, report } = self;
        if let Some(dir) = &report {
            // the report's fixed files (its strain plots are named after the gauges)
            let files: Vec<_> = ["report.md", "residuals.svg", "evidence.svg", "regions.svg", "before_after.svg"]
                .map(|f| dir.join(f))
                .into_iter()
                .collect();
            let outputs: Vec<_> = files.iter().map(|f| ("--report", Some(f.as_path()))).collect();
            refuse_overwriting(&outputs, &[("--data", Some(data.as_path())), ("--subject", args.subject_file())])?;
        }
        use tibiafmu::diagnosis::{self, tibia_model::TibiaModel};
        let measurements = Measurements::load(&data)?;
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
                use diagnosis::leg_model as leg;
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
                let leg = leg::DiagnosableLeg { problem: &problem, finer: &finer, subject: &subject };
                let d = diagnosis::diagnose(&leg, &measurements, &effects, &Default::default())?;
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
        Ok(())
    }
}

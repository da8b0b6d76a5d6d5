//! `tibiafmu diagnose-bench`: the diagnosis scored on synthetic data with a withheld effect.

use anyhow::Result;
use clap::Args;
use serde_json::json;

use super::output::print_json;
use super::{build, ModelArgs};

#[derive(Args)]
pub struct DiagnoseBench {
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
}

impl DiagnoseBench {
    pub fn run(self) -> Result<()> {
        let DiagnoseBench { model: args, replicates, noise, seed, effects, data } = self;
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
        Ok(())
    }
}

//! `tibiafmu calibrate`: Bayesian calibration of the materials against measured frequencies.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use super::output::print_json;
use super::{build, run_calibration, ModelArgs};

#[derive(Args)]
pub struct Calibrate {
    #[command(flatten)]
    model: ModelArgs,
    /// Measurement file (the shape of thomsen1990_excised_tibia.json), or `thomsen1990`
    /// for the bundled table 1 of the seed.
    #[arg(long)]
    data: PathBuf,
}

impl Calibrate {
    pub fn run(self) -> Result<()> {
        let Calibrate { model: args, data } = self;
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
        Ok(())
    }
}

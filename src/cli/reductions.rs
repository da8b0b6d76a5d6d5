//! `tibiafmu reductions`: the seed 000 model simplifications (a)-(g) and their effect on the
//! six lowest flexural frequencies.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use serde_json::json;

use super::output::print_json;
use super::{build, run_calibration, ModelArgs};

#[derive(Args)]
pub struct Reductions {
    #[command(flatten)]
    model: ModelArgs,
    /// Calibrate against this measurement file (or `thomsen1990`) first (default: prior
    /// mean materials).
    #[arg(long)]
    data: Option<PathBuf>,
}

impl Reductions {
    pub fn run(self) -> Result<()> {
        let Reductions { model: args, data } = self;
        let (subject, model) = build(&args, None)?;
        let values = match &data {
            Some(d) => run_calibration(&subject, &model, d)?.values,
            None => subject.materials.values(),
        };
        let g = [subject.materials.compact.g_over_e, subject.materials.cancellous.g_over_e];
        let rows = tibiafmu::beam::run_variants(&model.sections, g, model.options, &values)?;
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
        Ok(())
    }
}

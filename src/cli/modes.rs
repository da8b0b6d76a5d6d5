//! `tibiafmu modes`: free-free elastic modes with their type and energy fractions.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use serde_json::json;

use super::output::print_json;

use super::{build, run_calibration, ModelArgs};
use tibiafmu::beam::free_free;
use tibiafmu::beam::Variant;
use tibiafmu::material::MaterialValues;

#[derive(Args)]
pub struct Modes {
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
}

impl Modes {
    pub fn run(self) -> Result<()> {
        let Modes { model: args, count, variant, data } = self;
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
        Ok(())
    }
}

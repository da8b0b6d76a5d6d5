//! `tibiafmu sections`: section properties per station and material.

use anyhow::Result;
use clap::Args;
use serde_json::json;

use super::output::print_json;
use super::{build, ModelArgs};

#[derive(Args)]
pub struct Sections {
    #[command(flatten)]
    model: ModelArgs,
}

impl Sections {
    pub fn run(self) -> Result<()> {
        let Sections { model: args } = self;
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
        Ok(())
    }
}

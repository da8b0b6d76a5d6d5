//! `tibiafmu` command line: glue between the subject file, the core library and the user.
//! With `--json` each command prints exactly one JSON document on stdout.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use serde_json::json;

use tibiafmu::beam_model::{BeamModel, ModelOptions, Variant};
use tibiafmu::calibration::{calibrate, CalibrationOptions, CalibrationResult, FrequencyData};
use tibiafmu::material::MaterialValues;
use tibiafmu::modes::free_free;
use tibiafmu::section::{SectionOptions, TorsionMethod};
use tibiafmu::subject::Subject;
use tibiafmu::{default_subject, reductions};

#[derive(Parser)]
#[command(name = "tibiafmu", version, about = "Per-subject flexible human tibia: beam FE from section contours, free-free modes, Bayesian calibration")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Args, Clone)]
struct ModelArgs {
    /// Subject file (JSON), or `default` for the embedded default subject.
    #[arg(long, default_value = "default")]
    subject: String,
    /// Elements per station interval (1 = one element between adjacent sections, as the seed).
    #[arg(long, default_value_t = 1)]
    elements_per_segment: usize,
    /// How the torsion constant is computed from the contours.
    #[arg(long, value_enum, default_value_t = TorsionMethod::PrandtlFe)]
    torsion: TorsionMethod,
    /// Print one JSON document on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Free-free elastic modes with their type and energy fractions.
    Modes {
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
    },
    /// Bayesian calibration of E1, E2, rho1, rho2, rho3 against measured frequencies.
    Calibrate {
        #[command(flatten)]
        model: ModelArgs,
        /// Measurement file (the shape of thomsen1990_excised_tibia.json), or `thomsen1990`
        /// for the bundled table 1 of the seed.
        #[arg(long)]
        data: PathBuf,
    },
    /// Effect of the seed's model reductions (a)-(g) on the six lowest flexural frequencies.
    Reductions {
        #[command(flatten)]
        model: ModelArgs,
        /// Calibrate against this measurement file (or `thomsen1990`) first (default: prior
        /// mean materials).
        #[arg(long)]
        data: Option<PathBuf>,
    },
    /// Section properties per station and material.
    Sections {
        #[command(flatten)]
        model: ModelArgs,
    },
    /// Write the embedded default subject, or check a subject file.
    Subject {
        /// Print the embedded default subject as JSON (a starting point for your own).
        #[arg(long)]
        default: bool,
        /// Validate this subject file and summarise it.
        #[arg(long, conflicts_with = "default")]
        check: Option<PathBuf>,
    },
}

fn load_subject(name: &str) -> Result<Subject> {
    if name == "default" {
        return Ok(default_subject::subject());
    }
    Subject::from_file(name.as_ref()).with_context(|| format!("subject file {name}"))
}

fn build(args: &ModelArgs, variant: Option<Variant>) -> Result<(Subject, BeamModel)> {
    let subject = load_subject(&args.subject)?;
    let options = ModelOptions {
        elements_per_segment: args.elements_per_segment,
        section: SectionOptions { torsion: args.torsion, ..Default::default() },
        ..Default::default()
    }
    .with_variant(variant);
    let model = BeamModel::build(&subject, options).context("building the beam model")?;
    Ok((subject, model))
}

/// Thomsen (1990) table 1, bundled so `--data thomsen1990` needs no file.
const THOMSEN1990: &str = include_str!("../examples/data/thomsen1990_measured.json");

fn load_data(path: &PathBuf) -> Result<FrequencyData> {
    if path.as_os_str() == "thomsen1990" {
        return FrequencyData::from_json(THOMSEN1990).context("bundled Thomsen (1990) table 1");
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    FrequencyData::from_json(&text).with_context(|| format!("measurement file {}", path.display()))
}

fn run_calibration(subject: &Subject, model: &BeamModel, data: &PathBuf) -> Result<CalibrationResult> {
    let data = load_data(data)?;
    calibrate(model, &subject.materials, &data, &CalibrationOptions::default()).context("calibration")
}

fn print_json(v: &serde_json::Value) {
    println!("{}", serde_json::to_string_pretty(v).expect("JSON values serialise"));
}

fn main() {
    // Die quietly like other Unix tools when stdout is a closed pipe (`| head`).
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Modes { model: args, count, variant, data } => {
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
                print_json(&json!({"subject": subject.id, "variant": variant.map(|v| v.letter()), "dof": model.ndof(), "mass_kg": model.total_mass(&values), "modes": list}));
            } else {
                println!("{}: {} DOF, mass {:.4} kg", subject.id, model.ndof(), model.total_mass(&values));
                println!("{:>3} {:>9} {:>6}   FML    FAP    T      L", "#", "f [Hz]", "type");
                for (i, m) in modes.iter().enumerate() {
                    let f = &m.fractions;
                    println!("{:>3} {:>9.1} {:>6}   {:.3}  {:.3}  {:.3}  {:.3}", i + 1, m.f_hz, m.label(), f.fml, f.fap, f.t, f.l);
                }
            }
        }
        Command::Calibrate { model: args, data } => {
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
                println!("\nRMS deviation {:.2} %, max |deviation| {:.2} %, {} iterations, S = {:.3}", r.rms_deviation_pct, r.max_abs_deviation_pct, r.iterations, r.objective);
                println!("predicted (not fitted):");
                for p in &r.predicted {
                    println!("  {:<7} {:>8.1} Hz", p.label, p.model_hz);
                }
            }
        }
        Command::Reductions { model: args, data } => {
            let (subject, model) = build(&args, None)?;
            let values = match &data {
                Some(d) => run_calibration(&subject, &model, d)?.values,
                None => subject.materials.values(),
            };
            let g = [subject.materials.compact.g_over_e, subject.materials.cancellous.g_over_e];
            let rows = reductions::run(&model.sections, g, model.options, &values)?;
            if args.json {
                print_json(&json!({"subject": subject.id, "variants": rows}));
            } else {
                println!("variant  |change| range   per mode (FML-1 FAP-1 FML-2 FAP-2 FML-3 FAP-3) [%]");
                for r in &rows {
                    let per: Vec<String> = r.changes.iter().map(|c| format!("{:+6.2}", c.change_pct)).collect();
                    println!("({})  {:5.2}-{:5.2} %   {}   {}", r.variant, r.abs_change_range_pct[0], r.abs_change_range_pct[1], per.join(" "), r.description);
                }
            }
        }
        Command::Sections { model: args } => {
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
                                   "shear_coefficient": m.shear_coefficient})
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
                        s.y * 1e3, a(0), a(1), a(2), p.i22 * 1e12, p.i33 * 1e12, c.torsion_constant / c.polar(), c.shear_coefficient, p.angle.to_degrees()
                    );
                }
            }
        }
        Command::Subject { default, check } => {
            if default {
                println!("{}", default_subject::subject().to_json());
            } else if let Some(path) = check {
                let s = Subject::from_file(&path).with_context(|| format!("subject file {}", path.display()))?;
                eprintln!("{}: valid, {} stations over {:.1} mm, {} gauges, {} accelerometers", s.id, s.stations.len(), s.length() * 1e3, s.gauges.len(), s.accelerometers.len());
            } else {
                anyhow::bail!("give --default or --check FILE");
            }
        }
    }
    Ok(())
}

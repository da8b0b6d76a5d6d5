//! `tibiafmu cosim`: any FMI 2.0 Co-Simulation FMU run through its C ABI on a load table
//! (the libloading master), its gauge's peak strains beside seed 002 table 3.
//!
//! Every FMU this tool makes runs: the beam and the solid twin take all twelve joint loads and
//! give a rosette per gauge; the leg takes the loads across the bone (and a shaker force) and
//! gives axial strain per gauge. A table drives the inputs it has columns for; the others keep
//! their start values, and loads no input takes are named, not silently applied elsewhere.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use super::output::{print_json, refuse_non_finite, refuse_overwriting, write_atomic};
use tibiafmu::rosette::{seed002_in_vivo_range, SEED002_SIMULATION};
use tibiafmu::runtime::{Coverage, LoadFrame, LoadTable};

#[derive(Args)]
pub struct Cosim {
    /// The .fmu to run.
    #[arg(long)]
    fmu: PathBuf,
    /// Load table (CSV).
    #[arg(long)]
    loads: PathBuf,
    #[arg(long, value_enum, default_value_t = LoadFrame::Body)]
    frame: LoadFrame,
    /// Muscle-force table (CSV, `<muscle>.<point>.fx|fy|fz` columns as the gait2392 files).
    #[arg(long)]
    muscles: Option<PathBuf>,
    /// Segment kinematics table (CSV: `w_*`, `fd_al_*`, `fd_aO_*` or the `frame.*` input names).
    #[arg(long)]
    kinematics: Option<PathBuf>,
    /// Communication step [s].
    #[arg(long, default_value_t = 1e-3)]
    step: f64,
    /// Output table (CSV: t and every output variable).
    #[arg(short = 'o', long)]
    output: Option<PathBuf>,
    /// Gauge to report and plot.
    #[arg(long, default_value = "anteromedial_midshaft")]
    gauge: String,
    /// Write an SVG plot of the gauge's principal and max-shear strains.
    #[arg(long)]
    plot: Option<PathBuf>,
    #[arg(long)]
    json: bool,
    /// Most communication steps to run (as `simulate --max-steps`).
    #[arg(long, default_value_t = super::simulate::MAX_STEPS)]
    max_steps: u64,
}

impl Cosim {
    pub fn run(self) -> Result<()> {
        let Cosim { fmu, loads, frame, muscles, kinematics, step, output, gauge, plot, json: as_json, max_steps } = self;
        refuse_overwriting(
            &[("-o", output.as_deref()), ("--plot", plot.as_deref())],
            &[
                ("--fmu", Some(fmu.as_path())),
                ("--loads", Some(loads.as_path())),
                ("--muscles", muscles.as_deref()),
                ("--kinematics", kinematics.as_deref()),
            ],
        )?;
        if !(step.is_finite() && step > 0.0) {
            anyhow::bail!("--step must be a positive number of seconds, found {step}");
        }
        let loaded = tibiafmu::fmi::LoadedFmu::open(&fmu).with_context(|| format!("loading {}", fmu.display()))?;
        let inputs: Vec<String> =
            loaded.md.variables.iter().filter(|v| v.causality == model_description::Causality::Input).map(|v| v.name.clone()).collect();
        // muscle and kinematics tables drive the beam's muscle and frame inputs; a joint-load
        // table alone drives whichever of its loads the FMU takes
        let (table, coverage): (LoadTable, Coverage) = if muscles.is_some() || kinematics.is_some() {
            let table = LoadTable::from_files(&loads, muscles.as_deref(), kinematics.as_deref(), frame, &inputs)
                .with_context(|| format!("load tables {}", loads.display()))?;
            (table, Default::default())
        } else {
            LoadTable::from_file_covering(&loads, frame, &inputs).with_context(|| format!("load table {}", loads.display()))?
        };
        if !coverage.inputs_missing.is_empty() {
            eprintln!("note: the table has no column for {}: held at their start values", name_list(&coverage.inputs_missing));
        }
        if !coverage.columns_unused.is_empty() {
            eprintln!("note: the FMU has no input for {}: not applied", name_list(&coverage.columns_unused));
        }
        super::simulate::step_count(table.time[table.time.len() - 1] - table.time[0], step, max_steps)?;
        let balance = match (&muscles, &kinematics, frame) {
            (Some(m), Some(k), LoadFrame::OpensimTibia) => {
                let read = |p: &PathBuf| tibiafmu::text_file::read_utf8(p).with_context(|| format!("reading {}", p.display()));
                Some(
                    tibiafmu::runtime::free_body_balance(&read(&loads)?, &read(m)?, &read(k)?, &tibiafmu::runtime::GAIT2392_TIBIA_R, None)
                        .context("free-body balance")?,
                )
            }
            _ => None,
        };
        let run = tibiafmu::fmi::simulate(&loaded, &table, step).context("co-simulation")?;
        for r in &run.rows {
            refuse_non_finite(&format!("t = {} s", r[0]), run.names.iter().map(|n| n.as_str()).zip(r.iter().copied()))?;
        }
        if let Some(path) = &output {
            let mut csv = run.names.join(",");
            csv.push('\n');
            for r in &run.rows {
                csv.push_str(&r.iter().map(|v| format!("{v:.9e}")).collect::<Vec<_>>().join(","));
                csv.push('\n');
            }
            write_atomic(path, csv.as_bytes())?;
            eprintln!("wrote {} ({} rows)", path.display(), run.rows.len());
        }
        let col = |q: &str| run.names.iter().position(|n| n == &format!("{gauge}.{q}"));
        // a rosette (beam, solid) or, on the leg's bending beam, the axial strain alone
        let reading = match (col("principal_max"), col("principal_min"), col("shear_max"), col("axial")) {
            (Some(a), Some(b), Some(c), _) => GaugeReading::Rosette([a, b, c]),
            (_, _, _, Some(a)) => GaugeReading::Axial(a),
            _ => {
                let gauges: Vec<&str> = run.names.iter().filter_map(|n| n.strip_suffix(".axial")).collect();
                anyhow::bail!("the FMU has no gauge `{gauge}` (its gauges: {})", gauges.join(", "))
            }
        };
        let max = |i: usize| run.rows.iter().map(|r| r[i]).fold(f64::NEG_INFINITY, f64::max);
        let min = |i: usize| run.rows.iter().map(|r| r[i]).fold(f64::INFINITY, f64::min);
        let (peaks, series) = match reading {
            GaugeReading::Rosette([a, b, c]) => (
                json!({"principal_max": max(a), "principal_min": min(b), "shear_max": max(c)}),
                vec![(a, "max principal"), (b, "min principal"), (c, "max shear")],
            ),
            GaugeReading::Axial(a) => (json!({"axial_max": max(a), "axial_min": min(a)}), vec![(a, "axial")]),
        };
        if let Some(p) = &plot {
            let t: Vec<f64> = run.rows.iter().map(|r| r[0]).collect();
            let series: Vec<(String, Vec<f64>)> =
                series.iter().map(|(i, n)| (n.to_string(), run.rows.iter().map(|r| r[*i]).collect())).collect();
            tibiafmu::report::strains_svg(
                p,
                &format!("{gauge} strains through the FMU ({})", loads.file_name().and_then(|n| n.to_str()).unwrap_or("loads")),
                &t,
                &series,
            )
            .map_err(|e| anyhow::anyhow!("plot {}: {e}", p.display()))?;
            eprintln!("wrote {}", p.display());
        }
        let sim = SEED002_SIMULATION;
        let rosette = matches!(reading, GaugeReading::Rosette(_));
        // seed 002 table 3 gives principal and shear strains: nothing to set beside axial strain
        let seed =
            rosette.then(|| json!({"principal_max": sim.principal_max, "principal_min": sim.principal_min, "shear_max": sim.shear_max}));
        // the four axial midshaft gauges' peaks (the gauges the FMU has of them)
        let axial: Vec<(String, f64, f64)> = run
            .names
            .iter()
            .enumerate()
            .filter(|(_, n)| n.starts_with("midshaft_") && n.ends_with(".axial"))
            .map(|(i, n)| (n.trim_end_matches(".axial").to_string(), min(i), max(i)))
            .collect();
        let balance_json = balance.map(|b| {
            json!({"max_force_residual_n": b.force, "max_moment_residual_nm": b.moment, "max_force_residual_joints_only_n": b.force_joints_only,
                   "max_moment_residual_joints_only_nm": b.moment_joints_only, "peak_knee_force_n": b.peak_knee_force})
        });
        if as_json {
            print_json(&json!({
                "fmu": fmu.display().to_string(), "steps": run.rows.len() - 1, "step_s": step, "gauge": gauge,
                "peaks_microstrain": peaks, "seed002_table3_simulation": seed,
                "axial_gauges_microstrain": axial.iter().map(|(n, lo, hi)| json!({"gauge": n, "min": lo, "max": hi})).collect::<Vec<_>>(),
                "free_body_balance": balance_json,
                "inputs_not_in_table": coverage.inputs_missing, "table_columns_unused": coverage.columns_unused,
            }));
            return Ok(());
        }
        if let Some(b) = &balance {
            println!(
                "free-body balance of the load set on tibia_r (OpenSim geometry, segment mass {} kg): max residual {:.3e} N, {:.3e} N m ({:.1e} % of the peak knee force {:.1} N); joint reactions alone: {:.1} N ({:.1} %), {:.1} N m",
                tibiafmu::runtime::GAIT2392_TIBIA_R.mass,
                b.force,
                b.moment,
                100.0 * b.force / b.peak_knee_force,
                b.peak_knee_force,
                b.force_joints_only,
                100.0 * b.force_joints_only / b.peak_knee_force,
                b.moment_joints_only
            );
        }
        if rosette {
            let [max_lo, max_hi] = seed002_in_vivo_range(|r| Some(r.principal_max));
            let [min_lo, min_hi] = seed002_in_vivo_range(|r| Some(r.principal_min));
            let [shear_lo, shear_hi] = seed002_in_vivo_range(|r| r.shear_max);
            let shear_sim = sim.shear_max.unwrap_or(f64::NAN);
            println!("{gauge}, peaks over the run [microstrain]      this FMU   seed 002 table 3 (simulation / in vivo range)");
            let p = |q: &str| peaks[q].as_f64().unwrap_or(f64::NAN);
            println!(
                "  max principal strain                        {:>8.1}   {} / {max_lo}-{max_hi}",
                p("principal_max"),
                sim.principal_max
            );
            println!(
                "  min principal strain                        {:>8.1}   {} / {min_hi} to {min_lo}",
                p("principal_min"),
                sim.principal_min
            );
            println!("  max shear strain                            {:>8.1}   {shear_sim} / {shear_lo}-{shear_hi}", p("shear_max"));
        } else {
            let p = |q: &str| peaks[q].as_f64().unwrap_or(f64::NAN);
            println!("{gauge}, peaks over the run [microstrain]      this FMU");
            println!("  max axial strain                            {:>8.1}", p("axial_max"));
            println!("  min axial strain                            {:>8.1}", p("axial_min"));
            println!("  (the gauge reads axial strain only: seed 002 table 3's principal strains have no counterpart)");
        }
        for (n, lo, hi) in &axial {
            println!("  {n:<30} axial strain peaks [{lo:>8.1}, {hi:>8.1}]");
        }
        Ok(())
    }
}

/// Names for a note on stderr: all of a few, or the first few and how many more (the JSON
/// keeps the whole list).
fn name_list(names: &[String]) -> String {
    const SHOWN: usize = 6;
    if names.len() <= SHOWN {
        return names.join(", ");
    }
    format!("{} and {} more ({} in all)", names[..SHOWN].join(", "), names.len() - SHOWN, names.len())
}

/// The output columns a gauge has in an FMU.
#[derive(Clone, Copy)]
enum GaugeReading {
    /// principal_max, principal_min, shear_max
    Rosette([usize; 3]),
    /// axial only (the leg's bending beam)
    Axial(usize),
}

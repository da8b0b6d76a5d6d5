//! `tibiafmu simulate`: the reduced model's time response to a load table, in process (no FMU).

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use super::output::{print_json, refuse_non_finite, refuse_overwriting, AtomicFile};
use super::reduce::{model_inputs, reduce_body, reduction_settings, ReductionArgs, SolidArgs};

use super::{build, ModelArgs};
use tibiafmu::cosim::{modal_variables, Role};
use tibiafmu::reduction::ReducedModel;
use tibiafmu::runtime::{Hold, LoadFrame, LoadTable, Outputs, Simulation};

#[derive(Args)]
pub struct Simulate {
    #[command(flatten)]
    model: ModelArgs,
    #[command(flatten)]
    reduction: ReductionArgs,
    #[command(flatten)]
    solid: SolidArgs,
    /// Use this reduced model file instead of reducing the subject.
    #[arg(long)]
    reduced: Option<PathBuf>,
    /// Load table (CSV).
    #[arg(long)]
    loads: PathBuf,
    /// Layout of the load table.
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
    /// Inputs between steps: `first` = linear between table rows (exact first-order
    /// hold), `zero` = held at the value at the step's start (what a master does that
    /// sets inputs without derivatives).
    #[arg(long, value_enum, default_value_t = HoldArg::First)]
    hold: HoldArg,
    /// Start from the static (inertia-relief) deflection under the first row's loads
    /// instead of at rest, so the run does not ring at the start.
    #[arg(long)]
    start_in_equilibrium: bool,
    /// Output table (CSV, strains in microstrain, accelerations in m/s²).
    #[arg(short = 'o', long)]
    output: Option<PathBuf>,
    /// Most communication steps to run; a longer load table (or a smaller --step) is refused
    /// unless this allows it.
    #[arg(long, default_value_t = MAX_STEPS)]
    max_steps: u64,
}

/// Default step limit: 10⁶ steps is 1000 s of load table at the default 1 ms step (a gait
/// trial is seconds, a long treadmill recording minutes), about a minute of CPU and 1 GB of
/// table for the default subject (~30 000 steps/s, ~1 kB per CSV row); a table spanning
/// 9e9 s would otherwise step for years.
pub(super) const MAX_STEPS: u64 = 1_000_000;

/// Runs of at least this many steps show a progress bar (on stderr, when it is a terminal).
const PROGRESS_FROM_STEPS: u64 = 100_000;

/// The number of steps of `step` over `span` seconds, refused beyond `max_steps`.
pub(super) fn step_count(span: f64, step: f64, max_steps: u64) -> Result<u64> {
    let n = (span / step).round();
    if n.is_nan() || n > max_steps as f64 {
        anyhow::bail!(
            "the load table spans {span} s: {n:.3e} steps of {step} s, more than --max-steps {max_steps}; pass --max-steps {} (or a larger --step) to run it",
            if n.is_finite() && n < 1e18 { format!("{}", n as u64) } else { "N".into() }
        );
    }
    Ok(n as u64)
}

impl Simulate {
    pub fn run(self) -> Result<()> {
        let Simulate {
            model: args,
            reduction,
            solid,
            reduced,
            loads,
            frame,
            muscles,
            kinematics,
            step,
            hold,
            start_in_equilibrium,
            output,
            max_steps,
        } = self;
        let mut inputs = model_inputs(&args, &reduction, &solid);
        inputs.extend([
            ("--reduced", reduced.as_deref()),
            ("--loads", Some(loads.as_path())),
            ("--muscles", muscles.as_deref()),
            ("--kinematics", kinematics.as_deref()),
        ]);
        refuse_overwriting(&[("-o", output.as_deref())], &inputs)?;
        let rm = match &reduced {
            Some(p) => ReducedModel::from_json(&tibiafmu::text_file::read_utf8(p).with_context(|| format!("reading {}", p.display()))?)
                .with_context(|| format!("reduced model {}", p.display()))?,
            None => {
                let (subject, model) = build(&args, None)?;
                let mut settings = reduction_settings(&args, &reduction, &subject, &model)?;
                solid.apply(&mut settings)?;
                reduce_body(&subject, &settings)?.0
            }
        };
        let table = LoadTable::from_files(&loads, muscles.as_deref(), kinematics.as_deref(), frame, &rm.inputs)
            .with_context(|| format!("load tables {}", loads.display()))?;
        if !(step.is_finite() && step > 0.0) {
            anyhow::bail!("--step must be a positive number of seconds, found {step}");
        }
        let n = step_count(table.time[table.time.len() - 1] - table.time[0], step, max_steps)?;
        let mut file = output.as_deref().map(AtomicFile::create).transpose()?;
        let run = simulate(rm, &table, step, n, hold, start_in_equilibrium, file.as_mut().map(|f| f as &mut dyn std::io::Write))?;
        if let (Some(path), Some(file)) = (&output, file) {
            file.commit()?;
            eprintln!("wrote {} ({} rows)", path.display(), run.rows);
        }
        if args.json {
            print_json(&json!({"step_s": step, "steps": run.rows - 1, "gauges": run.peaks}));
        } else {
            println!("peak strains over {:.3} s at h = {step} s [microstrain]:", run.duration);
            for (name, p) in run.peaks.as_object().unwrap() {
                println!(
                    "  {name:<28} principal max {:>8.1}  principal min {:>8.1}  max shear {:>8.1}  axial [{:>8.1}, {:>8.1}]",
                    p["principal_max"].as_f64().unwrap(),
                    p["principal_min"].as_f64().unwrap(),
                    p["shear_max"].as_f64().unwrap(),
                    p["axial_min"].as_f64().unwrap(),
                    p["axial_max"].as_f64().unwrap()
                );
            }
        }
        Ok(())
    }
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum HoldArg {
    Zero,
    First,
}

struct Run {
    rows: usize,
    duration: f64,
    peaks: serde_json::Value,
}

/// Steps the reduced model through a load table, with first-order hold (exact for the table's
/// piecewise-linear interpolation) or zero-order hold, `n` steps; the table streams to `csv`,
/// numbers in full precision.
fn simulate(
    rm: ReducedModel,
    table: &LoadTable,
    step: f64,
    n: u64,
    hold: HoldArg,
    equilibrium: bool,
    mut csv: Option<&mut dyn std::io::Write>,
) -> Result<Run> {
    // the CSV's columns are the FMU's outputs, in the same order and with the same names
    let columns: Vec<String> = modal_variables(&rm).into_iter().filter(|v| v.role == Role::Output).map(|v| v.name).collect();
    let gauge_names: Vec<String> = rm.gauges.iter().map(|g| g.name.clone()).collect();
    let mut sim = Simulation::new(rm)?;
    let (t0, t1) = (table.time[0], *table.time.last().unwrap());
    let q = tibiafmu::rosette::QUANTITIES;
    let mut line = String::new();
    if let Some(w) = csv.as_mut() {
        writeln!(w, "t,{}", columns.join(","))?;
    }
    let bar = (n >= PROGRESS_FROM_STEPS).then(|| {
        let bar = indicatif::ProgressBar::new(n);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} steps [{elapsed_precise}, {eta} left]")
                .expect("a valid template"),
        );
        bar
    });
    let ni = table.names.len();
    let (mut u0, mut u1) = (vec![0.0; ni], vec![0.0; ni]);
    let mut out = Outputs::default();
    let mut ext = vec![[f64::INFINITY, f64::NEG_INFINITY]; gauge_names.len() * q.len()];
    let mut row = Vec::with_capacity(columns.len());
    if equilibrium {
        table.at(t0, &mut u0);
        sim.equilibrate(&u0);
    }
    for k in 0..=n {
        let t = t0 + k as f64 * step;
        table.at(t, &mut u0);
        sim.outputs(&u0, &mut out);
        row.clear();
        for (gi, r) in out.gauges.iter().enumerate() {
            for (qi, v) in [r.axial, r.hoop, r.shear, r.principal_max, r.principal_min, r.shear_max].into_iter().enumerate() {
                let v = v * 1e6;
                let e = &mut ext[gi * q.len() + qi];
                e[0] = e[0].min(v);
                e[1] = e[1].max(v);
                row.push(v);
            }
        }
        row.extend(out.sensors.iter().flatten());
        row.extend(&out.interface);
        refuse_non_finite(&format!("t = {t} s"), columns.iter().map(|c| c.as_str()).zip(row.iter().copied()))?;
        if let Some(w) = csv.as_mut() {
            line.clear();
            write!(line, "{t}")?;
            for v in &row {
                write!(line, ",{v}")?;
            }
            line.push('\n');
            w.write_all(line.as_bytes())?;
        }
        if let Some(b) = &bar {
            if k % 1024 == 0 {
                b.set_position(k);
            }
        }
        if k < n {
            match hold {
                HoldArg::First => {
                    table.at(t + step, &mut u1);
                    sim.step(step, Hold::First, &u0, Some(&u1))?;
                }
                HoldArg::Zero => sim.step(step, Hold::Zero, &u0, None)?,
            }
        }
    }
    let mut peaks = serde_json::Map::new();
    for (gi, g) in gauge_names.iter().enumerate() {
        let e = |qi: usize| ext[gi * q.len() + qi];
        peaks.insert(
            g.clone(),
            json!({"principal_max": e(3)[1], "principal_min": e(4)[0], "shear_max": e(5)[1],
                   "axial_max": e(0)[1], "axial_min": e(0)[0], "hoop_max": e(1)[1], "hoop_min": e(1)[0], "shear_strain_min": e(2)[0], "shear_strain_max": e(2)[1]}),
        );
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    Ok(Run { rows: n as usize + 1, duration: t1 - t0, peaks: serde_json::Value::Object(peaks) })
}

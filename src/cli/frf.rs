//! `tibiafmu frf`: drive-point accelerance for a run of seed 001 (runs 1-3 the pinned tibia
//! alone, runs 4-8 the viscoelastic leg).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use super::output::{print_json, refuse_non_finite, refuse_overwriting};
use super::{build, load_subject, ModelArgs};
use tibiafmu::beam::BeamModel;
use tibiafmu::subject::Subject;

#[derive(Args)]
pub struct Frf {
    #[command(flatten)]
    model: ModelArgs,
    /// `tibia` or `leg` (runs 1-3 are the tibia alone under either).
    #[arg(long = "model", default_value = "leg")]
    which: String,
    /// Seed 001 run number.
    #[arg(long)]
    run: usize,
    /// Frequencies over (0, 1000] Hz.
    #[arg(long, default_value_t = 50)]
    points: usize,
    /// `modal` (pinned modes to 5 kHz + static residual, exact for pinned ends), `full`
    /// (complex solve) or `auto` (modal when pinned, full when elastic).
    #[arg(long, default_value = "auto")]
    method: String,
    /// End supports: `pinned`, or elastic springs `TRANSLATIONAL,ROTATIONAL` (N/m, N m/rad).
    #[arg(long, default_value = "pinned")]
    supports: String,
    /// Read through a strapped accelerometer: `MASS,STIFFNESS,DAMPING` (kg, N/m, N s/m).
    #[arg(long, value_delimiter = ',')]
    sensor_mount: Option<Vec<f64>>,
    /// Leg runs: where the accelerometer sits, `bone` (at the drive point) or `skin` (over it).
    #[arg(long, default_value = "bone")]
    sensor: String,
    /// Leg mesh `STATIONS,AROUND,LAYERS` (seed 001: 11,7,2 = 15 hexahedra per segment).
    #[arg(long, value_delimiter = ',', default_values_t = [11usize, 7, 2])]
    mesh: Vec<usize>,
    /// Also write a PNG of all eight runs side by side (as the seed's figures).
    #[arg(long)]
    png: Option<PathBuf>,
}

impl Frf {
    pub fn run(self) -> Result<()> {
        let Frf { model: args, which, run, points, method, supports, sensor_mount, sensor, mesh, png } = self;
        refuse_overwriting(&[("--png", png.as_deref())], &[("--subject", args.subject_file())])?;
        if which != "tibia" && which != "leg" {
            anyhow::bail!("--model must be `tibia` or `leg`, found `{which}`");
        }
        if !(1..=8).contains(&run) {
            anyhow::bail!("seed 001 has runs 1-8, not {run}");
        }
        if !tibiafmu::viscoelastic::tibia_only(run) && which == "tibia" {
            anyhow::bail!("run {run} is a leg run (flesh, fibula, interosseous ligament); use --model leg");
        }
        if points < 2 {
            anyhow::bail!("--points must be at least 2");
        }
        let mount = match sensor_mount.as_deref() {
            Some(&[mass, stiffness, damping]) => {
                let m = tibiafmu::viscoelastic::SensorMount { mass, stiffness, damping };
                m.validate().map_err(|e| anyhow::anyhow!("--sensor-mount: {e}"))?;
                Some(m)
            }
            Some(v) => anyhow::bail!("--sensor-mount needs MASS,STIFFNESS,DAMPING, got {} values", v.len()),
            None => None,
        };
        let site = match sensor.as_str() {
            "bone" => tibiafmu::leg::SensorSite::Bone,
            "skin" => tibiafmu::leg::SensorSite::Skin,
            other => anyhow::bail!("--sensor must be `bone` or `skin`, found `{other}`"),
        };
        let density = match mesh[..] {
            [stations, around, layers] => tibiafmu::leg::MeshDensity { stations, around, layers },
            _ => anyhow::bail!("--mesh needs STATIONS,AROUND,LAYERS, got {} values", mesh.len()),
        };
        let supports = parse_supports(&supports)?;
        let f = tibiafmu::viscoelastic::sweep(1000.0, points);
        let one = |run: usize| -> Result<(tibiafmu::viscoelastic::Frf, String)> {
            if tibiafmu::viscoelastic::tibia_only(run) {
                tibia_run_frf(&args, run, &method, supports, mount.as_ref(), &f)
            } else {
                leg_run_frf(&args, run, &method, supports, site, mount.as_ref(), density, &f)
            }
        };
        let (frf, what) = one(run)?;
        for (f, a) in frf.f_hz.iter().zip(&frf.accelerance) {
            refuse_non_finite(&format!("{f} Hz"), [("accelerance", *a)])?;
        }
        if let Some(path) = &png {
            let mut all = Vec::new();
            for r in 1..=8 {
                all.push((format!("run {r}"), if r == run { frf.clone() } else { one(r)?.0 }));
            }
            tibiafmu::report::frf_grid_png(path, "Seed 001 runs 1-8: drive-point accelerance [m/s2/N] vs frequency [Hz]", &all)
                .map_err(anyhow::Error::msg)?;
        }
        if args.json {
            print_json(
                &json!({"run": run, "model": what, "f_hz": frf.f_hz, "accelerance": frf.accelerance, "peaks": frf.peaks, "unit": "m/s2 per N"}),
            );
        } else {
            println!("seed 001 run {run}: {what}");
            for p in &frf.peaks {
                println!("  peak {:>7.1} Hz  {:>10.3} m/s2/N", p.f_hz, p.amplitude);
            }
        }
        Ok(())
    }
}

/// The seed-001 shaker and accelerometer: the anteromedial midshaft gauge point, loaded and
/// read along the radial direction from the compact bone's centroid.
fn drive_point(subject: &Subject, model: &BeamModel) -> Result<tibiafmu::viscoelastic::DrivePoint> {
    let g = subject
        .gauge("anteromedial_midshaft")
        .ok_or_else(|| anyhow::anyhow!("the subject has no gauge `anteromedial_midshaft` to drive the FRF at"))?;
    let c = model.sections[g.station].materials[0].map(|m| m.centroid).unwrap_or([0.0, 0.0]);
    let (dx, dz) = (g.point[0] - c[0], g.point[1] - c[1]);
    let n = (dx * dx + dz * dz).sqrt();
    Ok(tibiafmu::viscoelastic::DrivePoint { node: model.station_node(g.station), arm: g.point, direction: [dx / n, 0.0, dz / n] })
}

/// `pinned` or `TRANSLATIONAL,ROTATIONAL`.
fn parse_supports(supports: &str) -> Result<Option<[f64; 2]>> {
    if supports == "pinned" {
        return Ok(None);
    }
    let v: Vec<f64> = supports
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow::anyhow!("--supports must be `pinned` or TRANSLATIONAL,ROTATIONAL, found `{supports}`"))?;
    let [translational, rotational] = v[..] else {
        anyhow::bail!("--supports needs two stiffnesses TRANSLATIONAL,ROTATIONAL, found `{supports}`")
    };
    Ok(Some([translational, rotational]))
}

/// Runs 1-3: the Timoshenko tibia alone.
fn tibia_run_frf(
    args: &ModelArgs,
    run: usize,
    method: &str,
    supports: Option<[f64; 2]>,
    mount: Option<&tibiafmu::viscoelastic::SensorMount>,
    f: &[f64],
) -> Result<(tibiafmu::viscoelastic::Frf, String)> {
    let (subject, model) = build(args, None)?;
    let law = tibiafmu::viscoelastic::seed_bone_law(run).map_err(anyhow::Error::msg)?;
    let sup = match supports {
        None => tibiafmu::viscoelastic::Supports::Pinned,
        Some([translational, rotational]) => tibiafmu::viscoelastic::Supports::Elastic { translational, rotational },
    };
    let tibia = tibiafmu::viscoelastic::PinnedTibia::supported(&model, &subject.materials.values(), law, sup)?;
    let point = drive_point(&subject, &model)?;
    let method = match method {
        "auto" if sup == tibiafmu::viscoelastic::Supports::Pinned => "modal",
        "auto" => "full",
        m => m,
    };
    let frf = match method {
        "modal" => tibia.modal(&point, model.ndof(), f, 5000.0)?,
        "full" => tibia.full(&point, model.ndof(), f)?,
        other => anyhow::bail!("--method for runs 1-3 must be `auto`, `modal` or `full`, found `{other}`"),
    };
    let frf = match mount {
        Some(m) => frf.through_mount(m),
        None => frf,
    };
    let ends = if supports.is_some() { "elastic" } else { "pinned" };
    Ok((frf, format!("tibia alone ({method}), {ends} ends, drive point anteromedial_midshaft")))
}

/// Runs 4-8: the viscoelastic leg.
#[allow(clippy::too_many_arguments)]
fn leg_run_frf(
    args: &ModelArgs,
    run: usize,
    method: &str,
    supports: Option<[f64; 2]>,
    site: tibiafmu::leg::SensorSite,
    mount: Option<&tibiafmu::viscoelastic::SensorMount>,
    density: tibiafmu::leg::MeshDensity,
    f: &[f64],
) -> Result<(tibiafmu::viscoelastic::Frf, String)> {
    use tibiafmu::viscoelastic::{ElasticSupports, EndConditions};
    let subject = load_subject(&args.subject)?;
    let mut law = tibiafmu::viscoelastic::seed_run(run).map_err(anyhow::Error::msg)?;
    if let Some([translational, rotational]) = supports {
        let e = ElasticSupports { translational, rotational, translational_damping: 0.0, rotational_damping: 0.0 };
        e.validate().map_err(|e| anyhow::anyhow!("--supports: {e}"))?;
        law.ends = EndConditions::Elastic(e);
    }
    let test = tibiafmu::leg::LegTest::for_run(&subject, density, &law).context("building the leg model")?;
    let method = if method == "auto" { "reduced" } else { method };
    let frf = match method {
        "reduced" => {
            let red = test.reduced(&Default::default(), site)?;
            red.frf(&law, &test.drive, &test.sensor(site)?, mount, f)?
        }
        "full" => test.full(&law, site, mount, f)?,
        other => anyhow::bail!("--method for the leg must be `auto`, `reduced` or `full`, found `{other}`"),
    };
    let ends = match law.ends {
        EndConditions::Pinned => "pinned ends".to_string(),
        EndConditions::Elastic(e) => format!("elastic ends {} N/m, {} N m/rad", e.translational, e.rotational),
    };
    Ok((frf, format!("leg ({method}, {} DOF), {ends}, drive point anteromedial_midshaft", test.model.ndof())))
}

//! Seed 001's shaker test on the leg: the assembled model of a subject for a run, the drive
//! point (the `anteromedial_midshaft` gauge site, pushed along the outward radial direction
//! from the tibia's centroid, the same point and direction as the tibia-only runs), the
//! sensor (the same point on the bone, or the skin over it), and the reduced model trained for
//! the run's end conditions.

use nalgebra::DVector;

use crate::beam::{BeamModel, ModelOptions};
use crate::leg::{LegError, LegModel, Parts};
use crate::leg::{LegMesh, MeshDensity};
use crate::leg::{ReducedLeg, ReductionSettings};
use crate::subject::Subject;
use crate::viscoelastic::{seed_run, EndConditions, LegRun};
use crate::viscoelastic::{Frf, SensorMount};

/// Where the accelerometer sits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SensorSite {
    /// On the bone at the drive point (the subcutaneous anteromedial tibia).
    Bone,
    /// On the skin node over the drive point (strapped over flesh).
    Skin,
}

pub struct LegTest {
    pub model: LegModel,
    /// Mesh station of the drive point and its direction `[d_x, d_z]`.
    pub station: usize,
    pub direction: [f64; 2],
    pub drive: DVector<f64>,
}

impl LegTest {
    /// The leg of `subject` on the end conditions of `run` (drive at the named gauge).
    pub fn new(subject: &Subject, density: MeshDensity, pinned: bool, gauge: &str) -> Result<LegTest, LegError> {
        let leg = subject.leg.as_ref().ok_or_else(|| LegError::Mesh(format!("subject {} has no `leg` section", subject.id)))?;
        let bm = BeamModel::build(subject, ModelOptions::default()).map_err(|e| LegError::Mesh(e.to_string()))?;
        let mesh = LegMesh::build(subject, &bm, leg, density).map_err(|e| LegError::Mesh(e.to_string()))?;
        let (station, direction) = site(subject, &mesh, gauge)?;
        let model = LegModel::build(mesh, Parts::Leg, pinned)?;
        let drive = model.tibia_point(station, direction);
        Ok(LegTest { model, station, direction, drive })
    }

    /// The same leg driven (or read) at another gauge.
    pub fn at_gauge(&self, subject: &Subject, gauge: &str) -> Result<(usize, [f64; 2]), LegError> {
        site(subject, &self.model.mesh, gauge)
    }

    /// The drive point of seed run `run` on the default gauge.
    pub fn for_run(subject: &Subject, density: MeshDensity, run: &LegRun) -> Result<LegTest, LegError> {
        Self::new(subject, density, run.ends == EndConditions::Pinned, "anteromedial_midshaft")
    }

    pub fn sensor(&self, site: SensorSite) -> Result<DVector<f64>, LegError> {
        match site {
            SensorSite::Bone => Ok(self.drive.clone()),
            SensorSite::Skin => self
                .model
                .skin_point(self.station, self.direction)
                .map(|(v, _)| v)
                .ok_or_else(|| LegError::Mesh("no skin in the model".into())),
        }
    }

    /// The reduced model trained on the seed's flesh and ligament laws for these end
    /// conditions (runs 4, 5, 7 pinned; 6, 8 elastic), for the drive input and, for a skin
    /// sensor, a force at the skin too (a mounted sensor's reaction acts there).
    pub fn reduced(&self, settings: &ReductionSettings, site: SensorSite) -> Result<ReducedLeg, LegError> {
        let laws = seed_training(self.model.pinned)?;
        let mut inputs = vec![self.drive.clone()];
        if site == SensorSite::Skin {
            inputs.push(self.sensor(site)?);
        }
        ReducedLeg::build(&self.model, &laws, &inputs, settings)
    }

    pub fn full(&self, run: &LegRun, site: SensorSite, mount: Option<&SensorMount>, f_hz: &[f64]) -> Result<Frf, LegError> {
        self.model.full_frf(run, &self.drive, &self.sensor(site)?, mount, f_hz)
    }
}

/// The mesh station nearest to gauge `gauge` and the outward radial direction `[d_x, d_z]`
/// from the tibia's centroid to the gauge point there.
fn site(subject: &Subject, mesh: &LegMesh, gauge: &str) -> Result<(usize, [f64; 2]), LegError> {
    let g = subject.gauge(gauge).ok_or_else(|| LegError::Mesh(format!("subject has no gauge `{gauge}`")))?;
    let yg = subject.stations[g.station].y;
    let station = mesh.nearest_station(yg);
    let c = mesh.tibia[station].centroid;
    let (dx, dz) = (g.point[0] - c[0], g.point[1] - c[1]);
    let n = (dx * dx + dz * dz).sqrt();
    Ok((station, [dx / n, dz / n]))
}

/// Seed runs 4-8 whose end conditions are pinned (or elastic).
pub fn seed_training(pinned: bool) -> Result<Vec<LegRun>, LegError> {
    let runs: Vec<LegRun> = (4..=8).map(seed_run).collect::<Result<_, _>>().map_err(LegError::Law)?;
    Ok(runs.into_iter().filter(|r| (r.ends == EndConditions::Pinned) == pinned).collect())
}

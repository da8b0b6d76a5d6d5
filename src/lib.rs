//! tibiafmu: a per-subject human tibia as a flexible body for other people's simulations.
//!
//! Each folder is one chapter of the physics; its `mod.rs` re-exports the folder's public
//! names, so `tibiafmu::beam::BeamModel` does not move when a file inside does. Layers, from
//! the ground up (a folder imports only from folders above it in this list):
//!
//! - `polygon`, `material`, `rosette`: plane polygons, the three materials, a gauge's strains;
//! - `subject`: the subject file (contours, joints, gauges, leg) and the embedded default;
//! - `section`, `linalg`, `sparse`: section properties; dense and sparse linear algebra;
//! - `beam`, `solid`, `viscoelastic`, `leg`: the four bodies (Timoshenko beam, solid twin,
//!   seed 001's viscoelastic tibia and leg);
//! - `estimation`: measurements, one Gauss–Newton with priors and Laplace evidence, calibration;
//! - `reduction`: Craig–Bampton of the beam or the solid into the reduced-model file;
//! - `runtime`: exact steppers, the floating frame, load tables;
//! - `cosim`: the slaves an FMU drives (no FMI in it); `fmi`: the FMI 2.0 C types, the
//!   packager and a libloading master; `diagnosis`: the sim-to-real gap; `report`: plots.
//!
//! The mechanics folders never import `cosim`, `fmi` or `diagnosis`; `cosim` never imports
//! `fmi`. See `README.md` for the tour.

pub mod beam;
pub mod cosim;
pub mod diagnosis;
pub mod estimation;
pub mod fmi;
pub mod leg;
pub mod linalg;
pub mod material;
pub mod polygon;
pub mod reduction;
pub mod report;
pub mod rosette;
pub mod runtime;
pub mod section;
pub mod solid;
pub mod sparse;
pub mod subject;
pub mod viscoelastic;

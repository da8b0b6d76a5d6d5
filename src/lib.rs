//! tibiafmu: a per-subject human tibia as a flexible body for other people's simulations.
//!
//! Each folder is one chapter of the physics; its `mod.rs` re-exports the folder's public
//! names, so `tibiafmu::beam::BeamModel` does not move when a file inside does. Layers, from
//! the ground up (a folder imports only from folders before it in this list):
//!
//! - `polygon`, `material`, `rosette`, `text_file`: plane polygons, the three materials, a
//!   gauge's strains, reading text files;
//! - `subject`: the subject file (contours, joints and their ports, gauges, leg) and the
//!   embedded default;
//! - `section`, `linalg`, `sparse`: section properties; dense and sparse linear algebra;
//! - `beam`, `solid`: the Timoshenko beam (seed 000) and its solid twin (seed 002);
//! - `reduction`: Craig–Bampton of the beam or the solid into the reduced-model file;
//! - `runtime`: exact steppers, the floating frame, load tables;
//! - `viscoelastic`, `leg`: seed 001's viscoelastic tibia and leg (their time domains are
//!   stepped by `runtime`'s exact LTI stepper);
//! - `estimation`: measurements, one Gauss–Newton with priors and Laplace evidence, calibration;
//! - `cosim`: the slaves an FMU drives (no FMI in it); `fmi`: the FMI 2.0 C types, the
//!   packager and a libloading master; `report`: plots; `diagnosis`: the sim-to-real gap.
//!
//! The mechanics folders never import `cosim`, `fmi` or `diagnosis`; `cosim` never imports
//! `fmi`. See `README.md` for the tour.

#![allow(clippy::neg_cmp_op_on_partial_ord, reason = "`!(x < tol)` is how checks here refuse NaN as well as values out of range")]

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
pub mod text_file;
pub mod viscoelastic;

//! tibiafmu core: a per-subject human tibia as a Timoshenko beam FE model built from its
//! cross-section contours (seed 000), its free-free modes and Bayesian calibration.
//!
//! The library knows nothing of FMI or the command line; see `README.md` for the tour.

pub mod band;
pub mod beam_model;
pub mod calibration;
pub mod cosim;
pub mod craig_bampton;
pub mod default_subject;
pub mod diagnosis;
pub mod driver;
pub mod eigen;
pub mod element;
pub mod fmi2;
pub mod frf;
pub mod geometry;
pub mod interface;
pub mod johnson_runs;
pub mod leg_fmu;
pub mod leg_frf;
pub mod leg_geometry;
pub mod leg_mesh;
pub mod leg_model;
pub mod leg_reduction;
pub mod leg_slave;
pub mod leg_time;
pub mod loads;
pub mod lti_stepper;
pub mod material;
pub mod mesh_io;
pub mod modal_stepper;
pub mod modes;
pub mod package;
pub mod plot;
pub mod recovery;
pub mod reduced_model;
pub mod reductions;
pub mod section;
pub mod simulation;
pub mod solid_element;
pub mod solid_material;
pub mod solid_mesh;
pub mod solid_model;
pub mod solid_modes;
pub mod solid_recovery;
pub mod solid_reduction;
pub mod sparse_craig_bampton;
pub mod sparse_eigen;
pub mod sparse_factor;
pub mod sparse_ordering;
pub mod spider;
pub mod sturm;
pub mod subject;
pub mod tetrahedron;
pub mod three_parameter_solid;

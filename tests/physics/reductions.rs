//! The seed's model-reduction findings (section 5) on the default subject at the calibrated
//! materials. Our bone is not Thomsen's, so each check is the qualitative finding with a
//! margin, not his exact range (README "Results" gives the numbers and why they differ).

use tibiafmu::beam as reductions;
use tibiafmu::beam::{BeamModel, ModelOptions};
use tibiafmu::estimation::{calibrate, CalibrationOptions, Measurements};

#[test]
fn reductions_reproduce_the_seeds_findings() {
    let s = tibiafmu::subject::default_subject();
    let m = BeamModel::build(&s, ModelOptions::default()).unwrap();
    let data = Measurements::from_json(include_str!("../../examples/data/thomsen1990_measured.json")).unwrap();
    let cal = calibrate(&m, &s.materials, &data, &CalibrationOptions::default()).unwrap();
    let rows = reductions::run_variants(&m.sections, [0.23, 0.23], m.options, &cal.values).unwrap();
    let range = |v: &str| rows.iter().find(|r| r.variant == v).unwrap().abs_change_range_pct;
    // (a) cancellous stiffness is negligible for flexure: seed <= 0.6 %, we allow 1 %
    assert!(range("a")[1] < 1.0, "(a) {:?}", range("a"));
    // (b) marrow mass is not: seed 5-7 %, we require 4-10 %
    assert!(range("b")[0] > 4.0 && range("b")[1] < 10.0, "(b) {:?}", range("b"));
    // (c) twist is almost insignificant: seed 0.5-1.5 %, we require < 1.5 %
    assert!(range("c")[1] < 1.5, "(c) {:?}", range("c"));
    // (d) shear deformation cannot be neglected: seed 2-18 %, rising with mode number
    assert!(range("d")[0] > 1.0 && range("d")[1] > 15.0, "(d) {:?}", range("d"));
    // (e) rotary inertia matters somewhat: seed 2-5 %, we require 1-5 %
    assert!(range("e")[0] > 1.0 && range("e")[1] < 5.0, "(e) {:?}", range("e"));
    // (g) the averaged uniform beam with a proximal mass is closer than (f) the mid-shaft one
    assert!(range("g")[1] < range("f")[1], "(f) {:?} (g) {:?}", range("f"), range("g"));
    // every reduction removes compliance or mass except (a): frequencies rise for b, d, e
    for v in ["b", "d", "e"] {
        let r = rows.iter().find(|r| r.variant == v).unwrap();
        assert!(r.changes.iter().all(|c| c.change_pct > 0.0), "({v}) must raise every frequency");
    }
}

#[test]
fn readme_example_subject_is_the_shipped_file() {
    // The README's complete example must be exactly examples/data/minimal_subject.json.
    let readme = include_str!("../../README.md");
    let block = readme.split("<!-- minimal-subject -->\n```json\n").nth(1).unwrap().split("```").next().unwrap();
    let a: serde_json::Value = serde_json::from_str(block).unwrap();
    let b: serde_json::Value = serde_json::from_str(include_str!("../../examples/data/minimal_subject.json")).unwrap();
    assert_eq!(a, b);
    let s = tibiafmu::subject::Subject::from_json(block).unwrap();
    BeamModel::build(&s, ModelOptions::default()).unwrap();
}

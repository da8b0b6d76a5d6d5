//! Seed 001's eight parameter runs (tables 1-4), read from the bundled transcription
//! `examples/data/johnson_leg_runs.json`. This is the one place where the tables are read and
//! where the ambiguous ones are interpreted.
//!
//! **Units of tables 2 and 3** (flesh, ligament). The columns are headed `B1 (GPa) x 10^4`,
//! `B2 (GPa) x 10^7`, `B4 (GPa) x 10^7`. We read them as "the printed number is the value
//! multiplied by 10^4 (10^7)", i.e. `B1 = 3.65e-4 GPa = 365 kPa`, `B2 = 3.45e-7 GPa = 345 Pa`,
//! `B4 = 12.4e-7 GPa = 1.24 kPa`. Reasons: (1) the other reading (value times 10^4 GPa) gives
//! moduli above bone's by orders of magnitude, and flesh cannot be stiffer than bone; (2) it
//! keeps the law valid (B1 ≥ B2, the instantaneous modulus above the relaxed), which reading
//! all three columns with the same factor would barely do; (3) it is the reading under
//! which the seed's findings hold: with B3 = 1e8/s (runs 4-6) the flesh is at its relaxed
//! 2G = 345 Pa at every frequency of the sweep, so "undamped flesh has little effect other
//! than lowering the natural frequencies" (run 4) — it is nearly pure mass; with B3 = 6000/s
//! (runs 7-8) its deviatoric modulus rises toward B1 with a large loss angle across 0.3-3 kHz,
//! which "broadens the peaks" (run 7). Table 3's run 5 multiplies B1, B2, B4 by a further 10^3.
//!
//! **Run 8's ligament.** Table 3 lists run 8 with the loose values, table 4 and the text
//! ("combines ... a stiffened interosseous ligament") call it tight. We follow table 4 and the
//! text: run 8's ligament is the tight ligament, which only table 3's run-5 row defines, so run
//! 8 takes that row whole (B3 = 1e8/s). Mixing it with the run-8 row's B3 = 6000/s instead
//! would make a ligament of 365 MPa instantaneous modulus relax across the band, and the
//! response one broad hump (measured: a single peak at 145 Hz) unlike the seed's figure 16.
//!
//! **Elastic end conditions** (runs 6, 8) have no values in the seed. We use
//! [`ELASTIC_SUPPORTS`]: translational springs of 2e5 N/m at each bone end (knee and ankle
//! joint capsules and the foot/thigh masses, soft enough that rigid-body motion of the shank
//! on its supports falls in the band, which is what "relaxed to allow rigid body motion"
//! requires) and no rotational restraint beyond the pinned case.

use crate::viscoelastic::ThreeParameterSolid;

/// Spring (and dashpot) supports at both ends of both bones.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ElasticSupports {
    /// Translational stiffness per bone end [N/m] (both transverse directions).
    pub translational: f64,
    /// Rotational stiffness per bone end [N m/rad] (both bending rotations).
    pub rotational: f64,
    /// Viscous damping in parallel [N s/m] and [N m s/rad] (0: elastic supports).
    pub translational_damping: f64,
    pub rotational_damping: f64,
}

impl ElasticSupports {
    pub fn validate(&self) -> Result<(), String> {
        let v = [self.translational, self.rotational, self.translational_damping, self.rotational_damping];
        if v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(format!("support stiffnesses and dampings must be finite and >= 0, found {v:?}"));
        }
        Ok(())
    }
}

/// End conditions of the leg.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum EndConditions {
    /// Both bones' end translations held, rotations free (seed runs 1-5, 7).
    Pinned,
    Elastic(ElasticSupports),
}

/// The seed gives no values for its elastic end conditions; see the module comment.
pub const ELASTIC_SUPPORTS: ElasticSupports =
    ElasticSupports { translational: 2e5, rotational: 0.0, translational_damping: 0.0, rotational_damping: 0.0 };

/// One run's laws and end conditions. `flesh` and `ligament` are None for runs 1-3.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LegRun {
    pub run: usize,
    pub bone: ThreeParameterSolid,
    pub flesh: Option<ThreeParameterSolid>,
    pub ligament: Option<ThreeParameterSolid>,
    pub ends: EndConditions,
}

/// The bundled transcription of seed 001's tables (`examples/data/johnson_leg_runs.json`).
const SEED_001_TABLES: &str = include_str!("../../examples/data/johnson_leg_runs.json");

/// Bone law of seed 001 run `n` (table 1; B1, B2, B4 printed in GPa).
pub fn seed_bone_law(run: usize) -> Result<ThreeParameterSolid, String> {
    let v: serde_json::Value = serde_json::from_str(SEED_001_TABLES).map_err(|e| e.to_string())?;
    let row = v["bone_table1"]
        .as_array()
        .and_then(|t| t.iter().find(|r| r["run"] == run))
        .ok_or_else(|| format!("seed 001 has runs 1-8, not {run}"))?;
    let g = |k: &str| row[k].as_f64().ok_or_else(|| format!("bone_table1 run {run}: `{k}` missing"));
    Ok(ThreeParameterSolid { b1: g("B1_GPa")? * 1e9, b2: g("B2_GPa")? * 1e9, b3: g("B3_per_s")?, b4: g("B4_GPa")? * 1e9 })
}

/// Runs 1-3 are the tibia alone on pinned ends; 4-8 add flesh, fibula and ligament.
pub fn tibia_only(run: usize) -> bool {
    (1..=3).contains(&run)
}

/// "3.65" or "3.65 x 10^3" as a number.
fn printed(v: &serde_json::Value) -> Result<f64, String> {
    if let Some(x) = v.as_f64() {
        return Ok(x);
    }
    let s = v.as_str().ok_or_else(|| format!("not a number: {v}"))?;
    let (m, e) = s.split_once("x 10^").ok_or_else(|| format!("cannot read `{s}`"))?;
    let m: f64 = m.trim().parse().map_err(|_| format!("cannot read `{s}`"))?;
    let e: i32 = e.trim().parse().map_err(|_| format!("cannot read `{s}`"))?;
    Ok(m * 10f64.powi(e))
}

/// A table 2/3 row in SI under the reading above.
fn tissue(row: &serde_json::Value) -> Result<ThreeParameterSolid, String> {
    let g = |k: &str| printed(&row[k]).map_err(|e| format!("{k}: {e}"));
    const GPA: f64 = 1e9;
    Ok(ThreeParameterSolid { b1: g("B1")? * 1e-4 * GPA, b2: g("B2")? * 1e-7 * GPA, b3: g("B3_per_s")?, b4: g("B4")? * 1e-7 * GPA })
}

/// Seed 001 run `run` (1-8).
pub fn seed_run(run: usize) -> Result<LegRun, String> {
    if !(1..=8).contains(&run) {
        return Err(format!("seed 001 has runs 1-8, not {run}"));
    }
    let v: serde_json::Value = serde_json::from_str(SEED_001_TABLES).map_err(|e| e.to_string())?;
    let bone = seed_bone_law(run)?;
    let t2 = &v["flesh_table2_as_printed"];
    let t3 = &v["ligament_table3_as_printed"];
    let (flesh, ligament) = match run {
        1..=3 => (None, None),
        4 | 6 => (Some(tissue(&t2["runs_4_5_6"])?), Some(tissue(&t3["runs_4_6"])?)),
        5 => (Some(tissue(&t2["runs_4_5_6"])?), Some(tissue(&t3["run_5_tight"])?)),
        7 => (Some(tissue(&t2["runs_7_8"])?), Some(tissue(&t3["runs_7_8"])?)),
        _ => {
            // run 8: the tight ligament (table 4), i.e. table 3's run-5 row
            (Some(tissue(&t2["runs_7_8"])?), Some(tissue(&t3["run_5_tight"])?))
        }
    };
    let ends = if run == 6 || run == 8 { EndConditions::Elastic(ELASTIC_SUPPORTS) } else { EndConditions::Pinned };
    Ok(LegRun { run, bone, flesh, ligament, ends })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_readings() {
        let r4 = seed_run(4).unwrap();
        let f = r4.flesh.unwrap();
        assert!((f.b1 - 365e3).abs() < 1e-6 && (f.b2 - 345.0).abs() < 1e-9 && (f.b4 - 1240.0).abs() < 1e-9 && f.b3 == 1e8);
        let r5 = seed_run(5).unwrap();
        assert!((r5.ligament.unwrap().b1 - 365e6).abs() < 1e-3 && r5.flesh == r4.flesh);
        let r8 = seed_run(8).unwrap();
        assert_eq!(r8.ligament, r5.ligament);
        assert_eq!(r8.flesh.unwrap().b3, 6000.0);
        assert!(matches!(r8.ends, EndConditions::Elastic(_)) && r4.ends == EndConditions::Pinned);
        for run in 1..=8 {
            let r = seed_run(run).unwrap();
            for law in [Some(r.bone), r.flesh, r.ligament].into_iter().flatten() {
                law.validate().unwrap();
            }
        }
        assert!(seed_run(9).is_err());
    }
}

//! The scipy reference shared by `benches/sparse_eigen.rs` and `tests/physics/sparse_eigen.rs`: the
//! tibia's fixed-interface matrices, written as .npy for `benches/scipy_eigsh.py`, run in a
//! venv this code creates (`target/scipy-venv`, scipy pinned, from PyPI).
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use faer::sparse::SparseColMat;
use tibiafmu::solid::LoftOptions;
use tibiafmu::solid::SolidModel;
use tibiafmu::solid::{Coupling, Tied};
use tibiafmu::sparse::submatrix;
use tibiafmu::sparse::LowRankMass;

/// K_II, M_II, a point per row, and M's low-rank terms (the tibia's marrow slabs).
pub type Fixed = (SparseColMat<usize, f64>, SparseColMat<usize, f64>, Vec<[f64; 3]>, Vec<LowRankMass>);

/// The tibia's fixed-interface problem: the solid twin of the default subject, knee and ankle
/// ports tied by rigid spiders (as the solid reduction in `reduction::reduce`), ports held:
/// K_II, M_II, and one point per row (the node, for the geometric ordering).
pub fn tibia_fixed_interface(o: &LoftOptions) -> Fixed {
    let s = tibiafmu::subject::default_subject();
    let model = SolidModel::from_subject(&s, o).unwrap();
    let spiders = tibiafmu::solid::joint_spiders(&s, &model, Coupling::Rigid).unwrap();
    let tied = Tied::new(&model.mesh.nodes, &spiders).unwrap();
    let (kw, mw) = (tied.congruence(&model.k), tied.congruence(&model.m));
    let nb = tied.n_boundary;
    let mut xyz = vec![[0.0; 3]; tied.n_w];
    for (d, row) in tied.rows.iter().enumerate() {
        if let [(c, v)] = row.as_slice() {
            if *v == 1.0 && *c >= nb {
                xyz[*c] = model.mesh.nodes[d / 3];
            }
        }
    }
    let interior: Vec<usize> = (nb..tied.n_w).collect();
    // the marrow slabs' mass terms on the interior unknowns (for the bordered Sturm check)
    let new_index: Vec<usize> = (0..tied.n_w).map(|c| if c >= nb { c - nb } else { usize::MAX }).collect();
    let terms = tibiafmu::reduction::tied_terms(&model.marrow_terms().unwrap(), &tied);
    let terms = terms.iter().filter_map(|t| t.restricted(&new_index)).collect();
    (submatrix(&kw, &interior), submatrix(&mw, &interior), xyz[nb..].to_vec(), terms)
}

fn write_npy_f64(path: &Path, v: &[f64]) {
    write_npy(path, "<f8", v.len(), &mut v.iter().flat_map(|x| x.to_le_bytes()));
}
fn write_npy_i64(path: &Path, v: &[usize]) {
    write_npy(path, "<i8", v.len(), &mut v.iter().flat_map(|&x| (x as i64).to_le_bytes()));
}
fn write_npy(path: &Path, dtype: &str, len: usize, bytes: &mut dyn Iterator<Item = u8>) {
    let mut header = format!("{{'descr': '{dtype}', 'fortran_order': False, 'shape': ({len},), }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    f.write_all(b"\x93NUMPY\x01\x00").unwrap();
    f.write_all(&(header.len() as u16).to_le_bytes()).unwrap();
    f.write_all(header.as_bytes()).unwrap();
    let buf: Vec<u8> = bytes.collect();
    f.write_all(&buf).unwrap();
}

/// K and M as CSC arrays for scipy, each on its own pattern with explicit zeros dropped (the
/// solid's K carries structural zeros where M couples marrow-slab nodes; scipy should not
/// factorise them).
pub fn export(dir: &Path, k: &SparseColMat<usize, f64>, m: &SparseColMat<usize, f64>) {
    std::fs::create_dir_all(dir).unwrap();
    for (name, a) in [("k", k), ("m", m)] {
        let a = a.as_ref();
        let (mut ptr, mut idx, mut val) = (vec![0usize], Vec::new(), Vec::new());
        for j in 0..a.ncols() {
            for (&i, &v) in a.row_idx_of_col_raw(j).iter().zip(a.val_of_col(j)) {
                if v != 0.0 {
                    idx.push(i);
                    val.push(v);
                }
            }
            ptr.push(idx.len());
        }
        write_npy_i64(&dir.join(format!("{name}_indptr.npy")), &ptr);
        write_npy_i64(&dir.join(format!("{name}_indices.npy")), &idx);
        write_npy_f64(&dir.join(format!("{name}.npy")), &val);
    }
}

pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map(PathBuf::from).unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target"))
}

fn venv_python() -> PathBuf {
    let venv = target_dir().join("scipy-venv");
    let python = venv.join("bin/python");
    if !python.exists() {
        let ok = Command::new("python3").args(["-m", "venv"]).arg(&venv).status().unwrap().success();
        assert!(ok, "python3 -m venv failed");
        let ok = Command::new(&python)
            .args(["-m", "pip", "install", "-q", "--disable-pip-version-check", "scipy==1.17.1", "numpy<3"])
            .status()
            .unwrap()
            .success();
        assert!(ok, "pip install scipy failed");
    }
    python
}

pub fn scipy(dir: &Path, k: usize, variant: &str) -> (f64, Vec<f64>) {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("benches/scipy_eigsh.py");
    let out = Command::new(venv_python()).arg(script).arg(dir).arg(k.to_string()).arg(variant).output().unwrap();
    assert!(out.status.success(), "scipy failed: {}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let t = v["seconds"].as_f64().unwrap();
    let mut w: Vec<f64> = v["omega2"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    w.sort_by(f64::total_cmp);
    (t, w)
}

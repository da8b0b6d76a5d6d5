//! The library that ships in every FMU loads on older Linux: it needs no glibc symbol version
//! above the baseline (RHEL/Rocky 8's 2.28; it is built against 2.17), and is stripped.

use crate::support;

use std::path::Path;

use object::{Object, ObjectSection};
use tibiafmu::fmi::{glibc_needed, GLIBC_BASELINE};

/// The newest `GLIBC_x.y` that `readelf -V` (binutils) lists among the file's version needs:
/// an independent reading of the same table.
fn readelf_newest_glibc(lib: &Path) -> Option<(u32, u32)> {
    let out = std::process::Command::new("readelf").args(["-V", "--wide"]).arg(lib).output().expect("readelf (binutils) runs");
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let needs = text.split("'.gnu.version_r'").nth(1)?;
    needs
        .split_whitespace()
        .filter_map(|w| w.strip_prefix("GLIBC_"))
        .filter_map(|v| {
            let mut p = v.split('.');
            Some((p.next()?.parse().ok()?, p.next().unwrap_or("0").parse().ok()?))
        })
        .max()
}

#[test]
fn the_shipped_library_needs_no_glibc_above_the_baseline_and_is_stripped() {
    let lib = support::fmu_library();
    let bytes = std::fs::read(&lib).unwrap();
    let needed = glibc_needed(&bytes).unwrap().expect("the library uses versioned glibc symbols");
    assert_eq!(readelf_newest_glibc(&lib), Some(needed), "object and readelf read the same needs");
    assert!(
        needed <= GLIBC_BASELINE,
        "{} needs glibc {}.{}, above the {}.{} baseline",
        lib.display(),
        needed.0,
        needed.1,
        GLIBC_BASELINE.0,
        GLIBC_BASELINE.1
    );
    let file = object::File::parse(&*bytes).unwrap();
    assert!(file.section_by_name(".symtab").is_none(), "stripped: no static symbol table");
    assert!(file.section_by_name(".debug_info").is_none(), "no debug info");
    assert!(file.section_by_name(".dynsym").is_some_and(|s| s.size() > 0), "the exports stay");
    eprintln!("shipped library: {} bytes, newest glibc needed {}.{}", bytes.len(), needed.0, needed.1);
    // the library a plain `cargo build` links on this machine is read the same way (it needs
    // this machine's glibc: what the portable build avoids)
    let host = support::target_dir().join(tibiafmu::fmi::LIBRARY_FILE);
    if host.is_file() {
        let hb = std::fs::read(&host).unwrap();
        let h = glibc_needed(&hb).unwrap();
        assert_eq!(readelf_newest_glibc(&host), h);
        eprintln!("host build: {} bytes, newest glibc needed {:?}", hb.len(), h);
    }
}

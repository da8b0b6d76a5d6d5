//! `tibiafmu package` as a release job calls it: the file's mode, and prebuilt libraries for
//! Windows and macOS checked by their file type (stand-ins with the real formats' headers).

use crate::support;

use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::Command;

use tibiafmu::fmi::{check_library, Platform};

/// Runs the binary with the given umask (set in the child only: the umask is per process).
fn tibiafmu_umask(umask: u32, args: &[&str]) -> (i32, String, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tibiafmu"));
    cmd.args(args);
    // SAFETY: umask is async-signal-safe; nothing else runs between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            libc::umask(umask as libc::mode_t);
            Ok(())
        });
    }
    let out = cmd.output().expect("binary runs");
    (out.status.code().unwrap_or(-1), String::from_utf8(out.stdout).unwrap(), String::from_utf8(out.stderr).unwrap())
}

#[test]
fn the_fmu_gets_the_mode_of_a_new_file_not_the_temporary_files() {
    let dir = tempfile::tempdir().unwrap();
    let lib = support::fmu_library();
    for (umask, mode) in [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)] {
        let out = dir.path().join(format!("tibia-{umask:o}.fmu"));
        let (code, _, err) =
            tibiafmu_umask(umask, &["package", "--subject", "default", "--library", lib.to_str().unwrap(), "-o", out.to_str().unwrap()]);
        assert_eq!(code, 0, "{err}");
        let got = std::fs::metadata(&out).unwrap().permissions().mode() & 0o777;
        assert_eq!(got, mode, "umask {umask:03o}: mode {got:03o}");
    }
}

// Stand-in libraries: the headers a loader reads first, laid out as the formats define them.

/// ELF64 header (System V gABI): class, data, type, machine.
fn elf(class64: bool, e_type: u16, machine: u16) -> Vec<u8> {
    let mut b = vec![0x7f, b'E', b'L', b'F', if class64 { 2 } else { 1 }, 1, 1, 0];
    b.resize(16, 0);
    b.extend(e_type.to_le_bytes());
    b.extend(machine.to_le_bytes());
    b.extend(1u32.to_le_bytes()); // e_version
    if class64 {
        b.extend([0u8; 24]); // entry, phoff, shoff
        b.extend(0u32.to_le_bytes()); // flags
        b.extend(64u16.to_le_bytes()); // ehsize
        b.extend(56u16.to_le_bytes()); // phentsize
        b.extend(0u16.to_le_bytes());
        b.extend(64u16.to_le_bytes()); // shentsize
        b.extend([0u8; 4]);
    } else {
        b.extend([0u8; 12]);
        b.extend(0u32.to_le_bytes());
        b.extend(52u16.to_le_bytes());
        b.extend(32u16.to_le_bytes());
        b.extend(0u16.to_le_bytes());
        b.extend(40u16.to_le_bytes());
        b.extend([0u8; 4]);
    }
    b.resize(256, 0);
    b
}

/// A PE image (Microsoft PE/COFF specification): DOS stub pointing at the PE signature, the
/// COFF header (machine, characteristics), the optional header (PE32+ magic 0x20b or PE32
/// 0x10b) with its 16 data directories, no sections.
fn pe(machine: u16, characteristics: u16, pe32_plus: bool) -> Vec<u8> {
    let mut b = vec![0u8; 0x40];
    b[0..2].copy_from_slice(b"MZ");
    b[0x3c..0x40].copy_from_slice(&0x40u32.to_le_bytes());
    b.extend(b"PE\0\0");
    let optional = if pe32_plus { 112 + 128 } else { 96 + 128 };
    b.extend(machine.to_le_bytes());
    b.extend(0u16.to_le_bytes()); // sections
    b.extend([0u8; 12]); // time, symbol table, symbols
    b.extend((optional as u16).to_le_bytes());
    b.extend(characteristics.to_le_bytes());
    let start = b.len();
    b.extend(if pe32_plus { 0x20bu16 } else { 0x10bu16 }.to_le_bytes());
    b.resize(start + optional, 0);
    let at = |field: usize| start + field;
    let (alignments, headers, dirs) = if pe32_plus { (32, 60, 108) } else { (32, 60, 92) };
    b[at(alignments)..at(alignments) + 4].copy_from_slice(&0x1000u32.to_le_bytes()); // section alignment
    b[at(alignments + 4)..at(alignments + 8)].copy_from_slice(&0x200u32.to_le_bytes()); // file alignment
    b[at(headers)..at(headers) + 4].copy_from_slice(&0x200u32.to_le_bytes()); // size of headers
    b[at(dirs)..at(dirs) + 4].copy_from_slice(&16u32.to_le_bytes());
    b.resize(0x400, 0);
    b
}

const IMAGE_FILE_DLL: u16 = 0x2000;
const IMAGE_FILE_EXECUTABLE_IMAGE: u16 = 0x0002;
const IMAGE_FILE_LARGE_ADDRESS_AWARE: u16 = 0x0020;

/// A Mach-O header (mach-o/loader.h): magic, CPU type, file type, no load commands.
fn macho(magic: u32, cputype: u32, filetype: u32) -> Vec<u8> {
    let mut b = Vec::new();
    for w in [magic, cputype, 3, filetype, 0, 0, 0, 0] {
        b.extend(w.to_le_bytes());
    }
    b.resize(4096, 0);
    b
}

const MH_MAGIC_64: u32 = 0xfeed_facf;
const MH_MAGIC: u32 = 0xfeed_face;
const CPU_X86_64: u32 = 0x0100_0007;
const CPU_ARM64: u32 = 0x0100_000c;
const CPU_PPC: u32 = 0x0000_0012;
const MH_DYLIB: u32 = 6;
const MH_EXECUTE: u32 = 2;

/// A universal binary (mach-o/fat.h, big-endian): one fat_arch per slice, slices 4 KiB aligned.
fn universal(slices: &[(u32, Vec<u8>)]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(0xcafe_babeu32.to_be_bytes());
    b.extend((slices.len() as u32).to_be_bytes());
    let mut offset = 4096u32;
    for (cpu, s) in slices {
        for w in [*cpu, 3, offset, s.len() as u32, 12] {
            b.extend(w.to_be_bytes());
        }
        offset += s.len().div_ceil(4096) as u32 * 4096;
    }
    for (_, s) in slices {
        b.resize(b.len().div_ceil(4096) * 4096, 0);
        b.extend(s);
    }
    b
}

#[test]
fn libraries_are_checked_by_their_file_type() {
    let dll = pe(0x8664, IMAGE_FILE_DLL | IMAGE_FILE_EXECUTABLE_IMAGE | IMAGE_FILE_LARGE_ADDRESS_AWARE, true);
    let dylib = macho(MH_MAGIC_64, CPU_X86_64, MH_DYLIB);
    let so = elf(true, 3, 62);
    assert_eq!(check_library(Platform::Win64, &dll).unwrap().architectures, ["x86-64"]);
    assert_eq!(check_library(Platform::Darwin64, &dylib).unwrap().architectures, ["x86-64"]);
    assert_eq!(check_library(Platform::Darwin64, &macho(MH_MAGIC_64, CPU_ARM64, MH_DYLIB)).unwrap().architectures, ["arm64"]);
    let fat = universal(&[(CPU_X86_64, dylib.clone()), (CPU_ARM64, macho(MH_MAGIC_64, CPU_ARM64, MH_DYLIB))]);
    assert_eq!(check_library(Platform::Darwin64, &fat).unwrap().architectures, ["x86-64", "arm64"]);
    assert_eq!(check_library(Platform::Linux64, &so).unwrap().glibc, None, "no version needs in a bare header");
    // the real library, as built for shipping
    let real = std::fs::read(support::fmu_library()).unwrap();
    assert!(check_library(Platform::Linux64, &real).unwrap().glibc.is_some());
    // each wrong file is refused, naming what it is
    let refused = |p: Platform, b: &[u8], says: &[&str]| {
        let e = check_library(p, b).unwrap_err();
        for s in says {
            assert!(e.contains(s), "{p}: `{e}` lacks `{s}`");
        }
    };
    refused(Platform::Win64, &so, &["a 64-bit ELF file (Linux)", "expected a 64-bit x86-64 PE DLL"]);
    refused(Platform::Win64, &dylib, &["Mach-O", "expected a 64-bit x86-64 PE DLL"]);
    refused(Platform::Win64, &pe(0x14c, IMAGE_FILE_DLL | IMAGE_FILE_EXECUTABLE_IMAGE, false), &["a 32-bit PE file"]);
    refused(Platform::Win64, &pe(0xaa64, IMAGE_FILE_DLL | IMAGE_FILE_EXECUTABLE_IMAGE, true), &["machine arm64"]);
    refused(Platform::Win64, &pe(0x8664, IMAGE_FILE_EXECUTABLE_IMAGE, true), &["an executable, not a shared library"]);
    refused(Platform::Darwin64, &dll, &["a 64-bit PE file (Windows)", "expected a 64-bit Mach-O dynamic library"]);
    refused(Platform::Darwin64, &macho(MH_MAGIC, 7, MH_DYLIB), &["a 32-bit Mach-O file"]);
    refused(Platform::Darwin64, &macho(MH_MAGIC_64, CPU_X86_64, MH_EXECUTE), &["an executable, not a shared library"]);
    refused(Platform::Darwin64, &universal(&[(CPU_X86_64, macho(MH_MAGIC_64, CPU_X86_64, MH_EXECUTE))]), &["slice 0", "executable"]);
    refused(Platform::Darwin64, &macho(MH_MAGIC_64, CPU_PPC | 0x0100_0000, MH_DYLIB), &["machine"]);
    refused(Platform::Linux64, &dll, &["PE file", "expected a 64-bit x86-64 ELF shared object"]);
    refused(Platform::Linux64, &elf(false, 3, 3), &["a 32-bit ELF file"]);
    refused(Platform::Linux64, &elf(true, 3, 183), &["machine arm64"]);
    refused(Platform::Linux64, &elf(true, 2, 62), &["an executable, not a shared library"]);
    refused(Platform::Linux64, &elf(true, 1, 62), &["a relocatable object"]);
    refused(Platform::Win64, b"#!/bin/sh\necho not a library\n", &["not an object file (starts with 23 21 2f 62)"]);
    refused(Platform::Win64, b"", &["not an object file (starts with nothing)"]);
}

fn entry(fmu: &Path, name: &str) -> Option<Vec<u8>> {
    let mut zip = zip::ZipArchive::new(std::fs::File::open(fmu).unwrap()).unwrap();
    let mut e = zip.by_name(name).ok()?;
    let mut b = Vec::new();
    std::io::Read::read_to_end(&mut e, &mut b).unwrap();
    Some(b)
}

#[test]
fn package_ships_a_library_per_platform() {
    let dir = tempfile::tempdir().unwrap();
    let (dll, dylib) = (dir.path().join("tibiafmu.dll"), dir.path().join("libtibiafmu_fmu.dylib"));
    let dll_bytes = pe(0x8664, IMAGE_FILE_DLL | IMAGE_FILE_EXECUTABLE_IMAGE | IMAGE_FILE_LARGE_ADDRESS_AWARE, true);
    let dylib_bytes =
        universal(&[(CPU_X86_64, macho(MH_MAGIC_64, CPU_X86_64, MH_DYLIB)), (CPU_ARM64, macho(MH_MAGIC_64, CPU_ARM64, MH_DYLIB))]);
    std::fs::write(&dll, &dll_bytes).unwrap();
    std::fs::write(&dylib, &dylib_bytes).unwrap();
    let lib = support::fmu_library();
    let out = dir.path().join("tibia.fmu");
    let win = format!("win64={}", dll.display());
    let mac = format!("darwin64={}", dylib.display());
    let linux = format!("linux64={}", lib.display());
    let (code, stdout, err) = tibiafmu_umask(
        0o022,
        &[
            "package",
            "--subject",
            "default",
            "--library",
            &win,
            "--library",
            &mac,
            "--library",
            &linux,
            "-o",
            out.to_str().unwrap(),
            "--json",
        ],
    );
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let libs = v["libraries"].as_array().unwrap();
    let platforms: Vec<&str> = libs.iter().map(|l| l["platform"].as_str().unwrap()).collect();
    assert_eq!(platforms, ["linux64", "win64", "darwin64"]);
    assert_eq!(libs[2]["architectures"], serde_json::json!(["x86-64", "arm64"]));
    assert_eq!(entry(&out, "binaries/win64/tibiafmu_beam.dll").unwrap(), dll_bytes);
    assert_eq!(entry(&out, "binaries/darwin64/tibiafmu_beam.dylib").unwrap(), dylib_bytes);
    assert_eq!(entry(&out, "binaries/linux64/tibiafmu_beam.so").unwrap(), std::fs::read(&lib).unwrap());
    // still a working FMU on this platform
    let fmu = tibiafmu::fmi::LoadedFmu::open(&out).unwrap();
    assert_eq!(fmu.version().0, "2.0");
    drop(fmu);
    // a wrong file is refused before any work, naming the platform, the file and the problem,
    // and leaves no FMU behind
    let bad = dir.path().join("bad.fmu");
    let elf_as_dll = format!("win64={}", lib.display());
    let (code, _, err) = tibiafmu_umask(0o022, &["package", "--subject", "default", "--library", &elf_as_dll, "-o", bad.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("win64") && err.contains(&lib.display().to_string()) && err.contains("a 64-bit ELF file (Linux)"), "{err}");
    assert!(!bad.exists());
    let (code, _, err) = tibiafmu_umask(0o022, &["package", "--library", &win, "--library", &win, "-o", bad.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("a second library for win64"), "{err}");
    let (code, _, err) = tibiafmu_umask(0o022, &["package", "--library", "win32=x.dll", "-o", bad.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(err.contains("unknown platform `win32`: one of linux64, win64, darwin64"), "{err}");
    assert!(!bad.exists());
}

//! The shared libraries of an FMU, one per FMI 2.0 platform (`binaries/<platform>/`, FMI 2.0
//! section 2.3): a library built elsewhere (a Windows or macOS release job) is packaged as it
//! is, so each is checked by its file type before it goes in — the right object format, 64-bit,
//! the platform's machine, a shared library — since a master finds a wrong one only when it
//! fails to load it, on the user's machine.
//!
//! The Linux library is also read for the newest glibc symbol version it needs: a library
//! linked against a new glibc does not load on older distributions (RHEL/Rocky 8: glibc 2.28).

use std::path::PathBuf;

use object::read::elf::{ElfFile64, FileHeader};
use object::{Architecture, BinaryFormat, FileKind, Object, ObjectKind};

/// The newest glibc the shipped Linux library may need: RHEL/Rocky 8's (2.28); the portable
/// build targets 2.17 (`.ci/portable-fmu-library`).
pub const GLIBC_BASELINE: (u32, u32) = (2, 28);

/// An FMI 2.0 platform an FMU ships a library for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Platform {
    Linux64,
    Win64,
    Darwin64,
}

impl Platform {
    pub const ALL: [Platform; 3] = [Platform::Linux64, Platform::Win64, Platform::Darwin64];

    /// The folder under `binaries/` (FMI 2.0: `linux64`, `win64`, `darwin64`).
    pub fn folder(self) -> &'static str {
        match self {
            Platform::Linux64 => "linux64",
            Platform::Win64 => "win64",
            Platform::Darwin64 => "darwin64",
        }
    }

    /// The library's file extension on the platform.
    pub fn extension(self) -> &'static str {
        match self {
            Platform::Linux64 => "so",
            Platform::Win64 => "dll",
            Platform::Darwin64 => "dylib",
        }
    }

    /// What the platform loads.
    fn expected(self) -> &'static str {
        match self {
            Platform::Linux64 => "a 64-bit x86-64 ELF shared object (.so)",
            Platform::Win64 => "a 64-bit x86-64 PE DLL (.dll)",
            Platform::Darwin64 => "a 64-bit Mach-O dynamic library (.dylib, x86-64 or arm64, or universal)",
        }
    }

    /// The platform this program runs on (None: one FMI 2.0 names no folder for).
    pub fn host() -> Option<Platform> {
        match (std::env::consts::OS, std::env::consts::ARCH) {
            ("linux", "x86_64") => Some(Platform::Linux64),
            ("windows", "x86_64") => Some(Platform::Win64),
            ("macos", "x86_64" | "aarch64") => Some(Platform::Darwin64),
            _ => None,
        }
    }

    /// The path of this platform's library inside the FMU.
    pub fn entry(self, model_identifier: &str) -> String {
        format!("binaries/{}/{model_identifier}.{}", self.folder(), self.extension())
    }
}

impl std::fmt::Display for Platform {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.folder())
    }
}

impl std::str::FromStr for Platform {
    type Err = String;
    fn from_str(s: &str) -> Result<Platform, String> {
        Platform::ALL
            .into_iter()
            .find(|p| p.folder() == s)
            .ok_or_else(|| format!("unknown platform `{s}`: one of linux64, win64, darwin64"))
    }
}

/// A prebuilt library for one platform: `PLATFORM=PATH` on the command line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlatformLibrary {
    pub platform: Platform,
    pub path: PathBuf,
}

impl std::str::FromStr for PlatformLibrary {
    type Err = String;
    fn from_str(s: &str) -> Result<PlatformLibrary, String> {
        let (p, path) = s.split_once('=').ok_or_else(|| format!("`{s}`: expected PLATFORM=PATH (e.g. win64=tibiafmu.dll)"))?;
        if path.is_empty() {
            return Err(format!("`{s}`: no path after `=`"));
        }
        Ok(PlatformLibrary { platform: p.parse()?, path: PathBuf::from(path) })
    }
}

/// What the check found in an accepted library.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LibraryFacts {
    /// The machines it contains (one, or several in a universal Mach-O).
    pub architectures: Vec<String>,
    /// ELF: the newest `GLIBC_x.y` symbol version it needs (None: needs no versioned glibc).
    pub glibc: Option<(u32, u32)>,
}

/// Names a file's format for an error message.
fn describe(kind: FileKind) -> &'static str {
    match kind {
        FileKind::Elf32 => "a 32-bit ELF file",
        FileKind::Elf64 => "a 64-bit ELF file (Linux)",
        FileKind::Pe32 => "a 32-bit PE file (Windows)",
        FileKind::Pe64 => "a 64-bit PE file (Windows)",
        FileKind::MachO32 => "a 32-bit Mach-O file",
        FileKind::MachO64 => "a 64-bit Mach-O file (macOS)",
        FileKind::MachOFat32 | FileKind::MachOFat64 => "a universal Mach-O file (macOS)",
        FileKind::Coff | FileKind::CoffBig | FileKind::CoffImport => "a COFF object or import library, not a linked DLL",
        FileKind::Archive => "a static library (ar archive)",
        _ => "an object file of another kind",
    }
}

fn kind_name(kind: ObjectKind) -> &'static str {
    match kind {
        ObjectKind::Relocatable => "a relocatable object (.o), not a shared library",
        ObjectKind::Executable => "an executable, not a shared library",
        ObjectKind::Core => "a core dump",
        _ => "not a shared library",
    }
}

fn arch_name(a: Architecture) -> String {
    match a {
        Architecture::X86_64 => "x86-64".into(),
        Architecture::Aarch64 => "arm64".into(),
        other => format!("{other:?}"),
    }
}

/// Checks that `bytes` are a library `platform` loads, and reads what the packager reports
/// about it. The error says what the file is instead.
pub fn check_library(platform: Platform, bytes: &[u8]) -> Result<LibraryFacts, String> {
    let want = platform.expected();
    let kind = FileKind::parse(bytes).map_err(|_| {
        let head: Vec<String> = bytes.iter().take(4).map(|b| format!("{b:02x}")).collect();
        format!("not an object file (starts with {}): expected {want}", if head.is_empty() { "nothing".into() } else { head.join(" ") })
    })?;
    let ok_kind = match platform {
        Platform::Linux64 => kind == FileKind::Elf64,
        Platform::Win64 => kind == FileKind::Pe64,
        Platform::Darwin64 => matches!(kind, FileKind::MachO64 | FileKind::MachOFat32 | FileKind::MachOFat64),
    };
    if !ok_kind {
        return Err(format!("{}: expected {want}", describe(kind)));
    }
    if matches!(kind, FileKind::MachOFat32 | FileKind::MachOFat64) {
        return universal(bytes, want);
    }
    let file = object::File::parse(bytes).map_err(|e| format!("{}, unreadable: {e}", describe(kind)))?;
    let arch = file.architecture();
    let arch_ok = match platform {
        Platform::Linux64 | Platform::Win64 => arch == Architecture::X86_64,
        Platform::Darwin64 => matches!(arch, Architecture::X86_64 | Architecture::Aarch64),
    };
    if !arch_ok {
        return Err(format!("{} for machine {}: expected {want}", describe(kind), arch_name(arch)));
    }
    if file.kind() != ObjectKind::Dynamic {
        return Err(format!("{} that is {}: expected {want}", describe(kind), kind_name(file.kind())));
    }
    let glibc = if file.format() == BinaryFormat::Elf { glibc_needed(bytes)? } else { None };
    Ok(LibraryFacts { architectures: vec![arch_name(arch)], glibc })
}

/// A universal Mach-O: every slice a 64-bit dynamic library, at least one for x86-64 or arm64.
fn universal(bytes: &[u8], want: &str) -> Result<LibraryFacts, String> {
    use object::read::macho::{FatArch, MachOFatFile32, MachOFatFile64};
    let slices: Vec<&[u8]> = match FileKind::parse(bytes) {
        Ok(FileKind::MachOFat64) => {
            let fat = MachOFatFile64::parse(bytes).map_err(|e| format!("universal Mach-O, unreadable: {e}"))?;
            fat.arches().iter().map(|a| a.data(bytes)).collect::<Result<_, _>>()
        }
        _ => {
            let fat = MachOFatFile32::parse(bytes).map_err(|e| format!("universal Mach-O, unreadable: {e}"))?;
            fat.arches().iter().map(|a| a.data(bytes)).collect::<Result<_, _>>()
        }
    }
    .map_err(|e| format!("universal Mach-O, a slice is unreadable: {e}"))?;
    let mut architectures = Vec::new();
    for (i, s) in slices.iter().enumerate() {
        let facts = check_library(Platform::Darwin64, s).map_err(|e| format!("universal Mach-O, slice {i}: {e}"))?;
        architectures.extend(facts.architectures);
    }
    if architectures.is_empty() {
        return Err(format!("a universal Mach-O with no slices: expected {want}"));
    }
    Ok(LibraryFacts { architectures, glibc: None })
}

/// The newest `GLIBC_x.y` version an ELF file's dynamic symbols need (its `.gnu.version_r`,
/// which `strip` keeps: the dynamic loader reads it).
pub fn glibc_needed(bytes: &[u8]) -> Result<Option<(u32, u32)>, String> {
    let bad = |e: object::Error| format!("ELF version needs unreadable: {e}");
    let elf = ElfFile64::<object::Endianness>::parse(bytes).map_err(bad)?;
    let endian = elf.endian();
    let sections = elf.elf_header().sections(endian, bytes).map_err(bad)?;
    let Some((mut needs, link)) = sections.gnu_verneed(endian, bytes).map_err(bad)? else {
        return Ok(None);
    };
    let strings = sections.strings(endian, bytes, link).map_err(bad)?;
    let mut newest = None;
    while let Some((_, mut aux)) = needs.next().map_err(bad)? {
        while let Some(a) = aux.next().map_err(bad)? {
            let name = String::from_utf8_lossy(a.name(endian, strings).map_err(bad)?).into_owned();
            if let Some(v) = parse_glibc_version(&name) {
                newest = newest.max(Some(v));
            }
        }
    }
    Ok(newest)
}

/// `GLIBC_2.34` → (2, 34); `GLIBC_PRIVATE` and other names → None.
fn parse_glibc_version(name: &str) -> Option<(u32, u32)> {
    let v = name.strip_prefix("GLIBC_")?;
    let (major, minor) = v.split_once('.').unwrap_or((v, "0"));
    let minor = minor.split('.').next()?;
    Some((major.parse().ok()?, minor.parse().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glibc_version_names() {
        assert_eq!(parse_glibc_version("GLIBC_2.34"), Some((2, 34)));
        assert_eq!(parse_glibc_version("GLIBC_2.2.5"), Some((2, 2)));
        assert_eq!(parse_glibc_version("GLIBC_PRIVATE"), None);
        assert_eq!(parse_glibc_version("GCC_3.0"), None);
        assert!(Some((2, 17)) < Some((2, 28)) && Some((2, 9)) < Some((2, 17)));
    }

    #[test]
    fn platform_library_arguments() {
        let l: PlatformLibrary = "win64=C:/x=y.dll".parse().unwrap();
        assert_eq!((l.platform, l.path), (Platform::Win64, PathBuf::from("C:/x=y.dll")));
        assert!("win32=a.dll".parse::<PlatformLibrary>().unwrap_err().contains("unknown platform `win32`"));
        assert!("a.dll".parse::<PlatformLibrary>().unwrap_err().contains("PLATFORM=PATH"));
        assert!("linux64=".parse::<PlatformLibrary>().unwrap_err().contains("no path"));
    }
}

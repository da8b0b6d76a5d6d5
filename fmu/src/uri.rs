//! `fmuResourceLocation` URIs as masters really pass them: `file:/abs`, `file:///abs`,
//! `file:////abs`, `file://localhost/abs`, percent-encoded, with or without a trailing slash.
//! On Windows the path after the slashes starts with a drive (`file:///C:/Users/...`, RFC 8089
//! appendix E.2): the leading `/` is not part of it.

use std::path::PathBuf;

/// The resources directory named by a `file:` URI.
pub fn resource_dir(uri: &str) -> Result<PathBuf, String> {
    let rest = uri.strip_prefix("file:").ok_or_else(|| "only file: URIs are supported".to_string())?;
    let rest = rest.strip_prefix("//localhost/").map(|r| format!("/{r}")).unwrap_or_else(|| rest.to_string());
    if rest.starts_with("//") && !rest.starts_with("///") && !rest[2..].starts_with('/') {
        // file://host/path: a remote host other than localhost
        let host = rest[2..].split('/').next().unwrap_or_default();
        if !host.is_empty() {
            return Err(format!("remote host `{host}` in a file: URI is not supported"));
        }
    }
    let path = format!("/{}", rest.trim_start_matches('/'));
    let decoded = percent_decode(&path)?;
    Ok(PathBuf::from(without_slash_before_drive(decoded, cfg!(windows))))
}

/// `/C:/dir` → `C:/dir` on Windows (`/C:/dir` is an ordinary, if odd, path elsewhere).
fn without_slash_before_drive(path: String, windows: bool) -> String {
    let b = path.as_bytes();
    let drive =
        b.len() >= 3 && b[0] == b'/' && b[1].is_ascii_alphabetic() && b[2] == b':' && (b.len() == 3 || matches!(b[3], b'/' | b'\\'));
    if windows && drive {
        path[1..].to_string()
    } else {
        path
    }
}

fn percent_decode(s: &str) -> Result<String, String> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = s.get(i + 1..i + 3).ok_or_else(|| format!("truncated percent escape at {i}"))?;
            out.push(u8::from_str_radix(hex, 16).map_err(|_| format!("bad percent escape `%{hex}`"))?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| "percent escapes do not form UTF-8".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_forms_masters_pass() {
        for uri in [
            "file:/tmp/a b/resources",
            "file:///tmp/a%20b/resources",
            "file:////tmp/a%20b/resources/",
            "file://localhost/tmp/a%20b/resources",
        ] {
            let p = resource_dir(uri).unwrap();
            assert_eq!(p.to_str().unwrap().trim_end_matches('/'), "/tmp/a b/resources", "{uri}");
        }
        assert!(resource_dir("http://x/y").is_err());
        assert!(resource_dir("file://server/share").unwrap_err().contains("server"));
        assert!(resource_dir("file:///tmp/%zz").is_err());
    }

    #[test]
    fn a_windows_drive_loses_the_slash_before_it() {
        assert_eq!(without_slash_before_drive("/C:/Users/a b/resources".into(), true), "C:/Users/a b/resources");
        assert_eq!(without_slash_before_drive("/d:".into(), true), "d:");
        assert_eq!(without_slash_before_drive("/C:/x".into(), false), "/C:/x", "not on Unix");
        assert_eq!(without_slash_before_drive("/Cd:/x".into(), true), "/Cd:/x");
        assert_eq!(without_slash_before_drive("/tmp/x".into(), true), "/tmp/x");
    }
}

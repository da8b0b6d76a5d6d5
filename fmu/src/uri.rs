//! `fmuResourceLocation` URIs as masters really pass them: `file:/abs`, `file:///abs`,
//! `file:////abs`, `file://localhost/abs`, percent-encoded, with or without a trailing slash.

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
    Ok(PathBuf::from(decoded))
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
}

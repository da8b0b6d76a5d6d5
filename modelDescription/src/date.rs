//! `generationDateAndTime` without a date crate: UTC only, so a plain
//! days-to-civil conversion is enough.

use std::time::{SystemTime, UNIX_EPOCH};

/// xs:dateTime in UTC for a Unix timestamp (seconds), e.g. `"1970-01-01T00:00:00Z"`.
pub fn date_time_utc(unix_seconds: u64) -> String {
    let days = (unix_seconds / 86_400) as i64;
    let secs = unix_seconds % 86_400;
    let (y, m, d) = civil_from_days(days);
    format!("{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z", secs / 3600, secs / 60 % 60, secs % 60)
}

/// [`date_time_utc`] for now (the Unix epoch if the clock is before it).
pub fn date_time_utc_now() -> String {
    let secs = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    date_time_utc(secs)
}

/// Proleptic Gregorian (year, month, day) of day `z` since 1970-01-01
/// (H. Hinnant's civil_from_days, on 400-year eras starting 1 March).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097); // [0, 146096]
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365; // [0, 399]
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100); // [0, 365]
    let mp = (5 * doy + 2) / 153; // [0, 11], March = 0
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    // Expected strings computed independently with Python's
    // datetime.fromtimestamp(t, timezone.utc); leap days and the last second
    // of a day catch off-by-one errors in the era arithmetic.
    #[test]
    fn known_dates() {
        assert_eq!(date_time_utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(date_time_utc(1_765_620_000), "2025-12-13T10:00:00Z");
        assert_eq!(date_time_utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(date_time_utc(1_709_251_199), "2024-02-29T23:59:59Z");
        assert_eq!(date_time_utc(4_102_444_799), "2099-12-31T23:59:59Z");
    }

    // The current time must at least have the xs:dateTime shape validate() accepts.
    #[test]
    fn now_has_the_right_shape() {
        let s = date_time_utc_now();
        assert_eq!(s.len(), 20);
        assert!(s.ends_with('Z') && &s[10..11] == "T", "{s}");
    }
}

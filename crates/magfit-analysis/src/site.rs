//! The site's field: the World Magnetic Model at `--lat`, `--lon`, `--alt` on `--date`
//! (core: `magfit::site`), dates, and the lines that set the fitted field against it.

use crate::options::{FieldFlags, SiteFlags, Units};
use crate::Error as CliError;
use magfit_io::output::WmmJson;

/// `--inclination`, checked; else the site's (`--lat`, `--lon`).
pub fn inclination(flags: &FieldFlags) -> Result<Option<f64>, CliError> {
    match flags.inclination {
        Some(i) if !(i.is_finite() && (-90.0..=90.0).contains(&i)) => Err(CliError::input(
            "--inclination",
            None,
            format!("must be between -90 and 90 degrees, got {i}"),
        )),
        Some(i) => Ok(Some(i)),
        None => Ok(site(&flags.site)?.map(|s| s.field.inclination_deg)),
    }
}

/// The site `--lat`, `--lon`, `--alt`, `--date` name and the World Magnetic Model's field
/// there (`None` without them); an error naming the flag that is outside the model.
pub fn site(flags: &SiteFlags) -> Result<Option<WmmJson>, CliError> {
    let (Some(lat), Some(lon)) = (flags.lat, flags.lon) else { return Ok(None) };
    let (year, month, day) = match &flags.date {
        Some(d) => parse_date(d).ok_or_else(|| {
            CliError::input("--date", None, format!("{d:?} is not a date written YYYY-MM-DD"))
        })?,
        None => today(),
    };
    let altitude_m = flags.alt.unwrap_or(0.0);
    let site = magfit::site::Site {
        latitude_deg: lat,
        longitude_deg: lon,
        altitude_m,
        year,
        day: ordinal(year, month, day),
    };
    let field = site.field().map_err(|e| {
        let why = e.to_string();
        let flag = ["latitude", "longitude", "height", "date"]
            .iter()
            .zip(["--lat", "--lon", "--alt", "--date"])
            .find(|(w, _)| why.contains(*w))
            .map_or("--lat", |(_, f)| f);
        CliError::input(flag, None, why)
    })?;
    Ok(Some(WmmJson {
        latitude_deg: lat,
        longitude_deg: lon,
        altitude_m,
        date: format!("{year:04}-{month:02}-{day:02}"),
        field,
        field_ratio: None,
    }))
}

/// `YYYY-MM-DD` as year, month, day, when it is a date.
fn parse_date(text: &str) -> Option<(i32, u8, u8)> {
    let mut parts = text.trim().splitn(3, '-');
    let year: i32 = parts.next()?.parse().ok()?;
    let month: u8 = parts.next()?.parse().ok()?;
    let day: u8 = parts.next()?.parse().ok()?;
    ((1..=12).contains(&month) && day >= 1 && day <= days_in(year, month)).then_some((year, month, day))
}

fn leap(year: i32) -> bool {
    (year % 4 == 0 && year % 100 != 0) || year % 400 == 0
}

fn days_in(year: i32, month: u8) -> u8 {
    match month {
        2 if leap(year) => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

/// The day of the year, 1–366.
fn ordinal(year: i32, month: u8, day: u8) -> u16 {
    (1..month).map(|m| days_in(year, m) as u16).sum::<u16>() + day as u16
}

/// Today's date (UTC), from the system clock.
fn today() -> (i32, u8, u8) {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    date_of_unix(secs)
}

/// The UTC date `secs` seconds after 1970-01-01, as `YYYY-MM-DD`.
pub fn date_text(secs: u64) -> String {
    let (y, m, d) = date_of_unix(secs);
    format!("{y:04}-{m:02}-{d:02}")
}

fn date_of_unix(secs: u64) -> (i32, u8, u8) {
    let mut days = (secs / 86_400) as i64;
    let mut year = 1970;
    loop {
        let n = if leap(year) { 366 } else { 365 };
        if days < n {
            break;
        }
        days -= n;
        year += 1;
    }
    let mut month = 1;
    while days >= days_in(year, month) as i64 {
        days -= days_in(year, month) as i64;
        month += 1;
    }
    (year, month, days as u8 + 1)
}

/// The site's lines: the model's field there, and the fitted `field` against it in the
/// input's `units` (or which unit would make it the site's). Sets `wmm.field_ratio`.
pub fn site_lines(wmm: &mut WmmJson, field: f64, units: Option<Units>) -> String {
    let f = &wmm.field;
    let ns = if wmm.latitude_deg >= 0.0 { "N" } else { "S" };
    let ew = if wmm.longitude_deg >= 0.0 { "E" } else { "W" };
    let mut text = format!(
        "site      WMM at {:.4}° {ns} {:.4}° {ew}, {} m, {}: F {:.0} ± {:.0} nT, inclination {:.2} ± {:.2}°, \
         declination {:.2} ± {:.2}°\n",
        wmm.latitude_deg.abs(),
        wmm.longitude_deg.abs(),
        wmm.altitude_m,
        wmm.date,
        f.field_nt,
        f.field_uncertainty_nt,
        f.inclination_deg,
        f.inclination_uncertainty_deg,
        f.declination_deg,
        f.declination_uncertainty_deg
    );
    text += &wmm.outside_models_line();
    let nt_per_unit = |u: Units| u.gauss().map(|g| g * 1e5);
    match units.and_then(nt_per_unit) {
        Some(nt) => {
            let ratio = field * nt / f.field_nt;
            wmm.field_ratio = Some(ratio);
            let off = (ratio - 1.0) * 100.0;
            let word = if off < 0.0 { "below" } else { "above" };
            let line =
                format!("the fitted field, {:.0} nT, is {:.1} % {word} the site's", field * nt, off.abs());
            if (ratio - 1.0).abs() > magfit::site::FIELD_TOLERANCE {
                text += &format!(
                    "          {line}: not the Earth's field here (ArduPilot refuses a calibration 30 % off); check \
                     --units, or steel, a magnet or electronics near the sensor\n"
                );
            } else {
                text += &format!("          {line}\n");
            }
        }
        None => {
            let fits = Units::ALL.into_iter().find(|&u| {
                nt_per_unit(u)
                    .is_some_and(|nt| (field * nt / f.field_nt - 1.0).abs() <= magfit::site::FIELD_TOLERANCE)
            });
            text += &match fits {
                Some(u) => format!(
                    "          the field is the site's if the input is in {} (--units {})\n",
                    u.name(),
                    u.name()
                ),
                None => "          the field is the site's in no unit: raw counts, or a disturbed site\n"
                    .to_string(),
            };
        }
    }
    text
}

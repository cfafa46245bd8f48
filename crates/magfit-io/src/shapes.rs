//! The shapes a file of readings comes in besides a plain table, and how each line of
//! them becomes a table row: MotionCal's `Raw:`/`Uni:` lines (what `magfit live --record`
//! writes), label–value lines (`Mx 144 My -270 Mz 415`, `X=1 Y=2 Z=3`, `mag x: 1, y: 2,
//! z: 3`), JSON lines (`{"mx": 1, …}`, `{"mag": [x, y, z]}`), and a serial monitor's time
//! of day before each line (`12:34:56.789 -> 552,-854,3761`). A table may also start
//! with lines that are not the table (a board's banner), name its columns in a `#`
//! comment, or carry a row of units under its header: [`prelude`] finds them.
//!
//! Each shape is told from the first lines of the file ([`detect`]); the reader then
//! reads the rewritten lines as a table, one rewritten line per line of the file, so
//! that line numbers in messages stay the file's.

use serde_json::Value;

/// How the lines of a file are read.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum Shape {
    /// Delimited numbers, perhaps under a header: the reader's own path.
    #[default]
    Table,
    /// MotionCal's lines: `Raw:` nine integers, the magnetometer last in 0.1 µT; `Uni:`
    /// nine numbers, the magnetometer last in µT.
    MotionCal,
    /// Label–value pairs; the labels of the lines read, in order (others are skipped).
    Labelled(Vec<String>),
    /// A JSON object per line; its numeric leaves, flattened (`mag: [x, y, z]` becomes
    /// `mag_x, mag_y, mag_z`).
    Json(Vec<String>),
    /// A serial monitor's time of day (`hh:mm:ss.mmm -> `) before each line of another
    /// shape: read as a leading column `t_s`, seconds since midnight.
    Stamped(Box<Shape>),
    /// A date and time (ISO 8601: `2024-05-01T12:00:00.123Z`, `2024-05-01 12:00:00`) as the
    /// first field of a table's rows: read as seconds since 1970 (UTC; an offset such as
    /// `+02:00` taken off).
    Dated,
    /// Only the rows of another shape whose 0-based `column` holds `value`: one
    /// magnetometer of several that share the rows (ArduPilot's `MAG` rows with their
    /// instance `I`).
    Only {
        /// The instance column.
        column: usize,
        /// The instance kept.
        value: i64,
        /// How the lines are read before.
        inner: Box<Shape>,
    },
}

/// The column names MotionCal's lines are read under.
const MOTIONCAL: [&str; 9] =
    ["acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z", "mag_x_uT", "mag_y_uT", "mag_z_uT"];

impl Shape {
    /// The header the rewritten lines are read under (`None`: the file's own, if any).
    pub fn header(&self) -> Option<Vec<String>> {
        match self {
            Shape::Table | Shape::Dated => None,
            Shape::Stamped(inner) => {
                inner.header().map(|h| core::iter::once("t_s".to_string()).chain(h).collect())
            }
            Shape::MotionCal => Some(MOTIONCAL.iter().map(|s| s.to_string()).collect()),
            Shape::Labelled(labels) | Shape::Json(labels) => Some(labels.clone()),
            Shape::Only { inner, .. } => inner.header(),
        }
    }

    /// A line of the file as a table row (`None`: not a reading of this shape, skipped).
    pub fn rewrite(&self, line: &str) -> Option<String> {
        match self {
            Shape::Table => Some(line.to_string()),
            Shape::MotionCal => motioncal(line).map(|v| join(&v)),
            Shape::Labelled(labels) => {
                let pairs = pairs(line)?;
                let names: Vec<String> = normalised(pairs.iter().map(|(l, _)| l.as_str()));
                (&names == labels).then(|| join(&pairs.iter().map(|(_, v)| *v).collect::<Vec<_>>()))
            }
            Shape::Json(keys) => {
                let leaves = json_leaves(line)?;
                let values: Option<Vec<f64>> =
                    keys.iter().map(|k| leaves.iter().find(|(n, _)| n == k).map(|(_, v)| *v)).collect();
                values.map(|v| join(&v))
            }
            Shape::Dated => Some(match dated(line) {
                Some((t, rest)) => format!("{t}{rest}"),
                None => line.to_string(),
            }),
            Shape::Only { column, value, inner } => {
                let row = inner.rewrite(line)?;
                // A header or a units row has no number there: kept.
                match fields(&row).get(*column).and_then(|f| f.trim_matches('"').parse::<f64>().ok()) {
                    Some(v) if v != *value as f64 => None,
                    _ => Some(row),
                }
            }
            Shape::Stamped(inner) => {
                let (t, rest) = stamped(line)?;
                if **inner != Shape::Table {
                    return inner.rewrite(rest).map(|row| format!("{t},{row}"));
                }
                let first = rest.split([',', ';', '\t', ' ']).find(|f| !f.is_empty())?;
                let delimiter = [',', ';', '\t'].into_iter().find(|&d| rest.contains(d)).unwrap_or(' ');
                Some(if first.trim().parse::<f64>().is_ok() {
                    format!("{t}{delimiter}{rest}")
                } else {
                    format!("t_s{delimiter}{rest}")
                })
            }
        }
    }

    /// For a person: what the lines were read as (`None` for a table).
    pub fn describe(&self) -> Option<String> {
        match self {
            Shape::Table => None,
            Shape::MotionCal => Some("MotionCal's Raw:/Uni: lines".into()),
            Shape::Labelled(l) => Some(format!("label–value lines ({})", l.join(", "))),
            Shape::Json(k) => Some(format!("JSON lines ({})", k.join(", "))),
            Shape::Stamped(inner) => Some(format!(
                "{} after a serial monitor's time of day (read as t_s)",
                inner.describe().unwrap_or_else(|| "rows".into())
            )),
            Shape::Dated => Some("rows with a date and time first (read as seconds since 1970)".into()),
            Shape::Only { column, value, inner } => Some(format!(
                "{} whose column {} is {value}",
                inner.describe().unwrap_or_else(|| "the rows".into()),
                column + 1
            )),
        }
    }
}

fn join(values: &[f64]) -> String {
    values.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(",")
}

/// The readings of a MotionCal line, the magnetometer in µT.
fn motioncal(line: &str) -> Option<Vec<f64>> {
    let (rest, scale) = match (line.strip_prefix("Raw:"), line.strip_prefix("Uni:")) {
        (Some(r), _) => (r, 0.1),
        (_, Some(r)) => (r, 1.0),
        _ => return None,
    };
    let mut v: Vec<f64> = rest
        .split([',', ';', '\t', ' '])
        .filter(|f| !f.is_empty())
        .map(|f| f.trim().parse::<f64>().ok())
        .collect::<Option<_>>()?;
    if v.len() != 9 {
        return None;
    }
    v[6..].iter_mut().for_each(|m| *m *= scale);
    Some(v)
}

/// A number at the start of `text`: its value and length.
fn leading_number(text: &str) -> Option<(f64, usize)> {
    let b = text.as_bytes();
    let mut i = 0;
    if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
        i += 1;
    }
    let digits = |i: &mut usize| {
        let s = *i;
        while *i < b.len() && b[*i].is_ascii_digit() {
            *i += 1;
        }
        *i > s
    };
    let int = digits(&mut i);
    let mut frac = false;
    if i < b.len() && b[i] == b'.' {
        i += 1;
        frac = digits(&mut i);
    }
    if !int && !frac {
        return None;
    }
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        let mut j = i + 1;
        if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
            j += 1;
        }
        let s = j;
        while j < b.len() && b[j].is_ascii_digit() {
            j += 1;
        }
        if j > s {
            i = j;
        }
    }
    text[..i].parse().ok().map(|v| (v, i))
}

/// A line of label–value pairs: each number with the text before it as its label. `None`
/// unless there are three or more numbers and every one has a label with a letter in it
/// (a table row has no labels; a date's numbers have none).
pub fn pairs(line: &str) -> Option<Vec<(String, f64)>> {
    let mut out = Vec::new();
    let mut label = String::new();
    let mut rest = line;
    while !rest.is_empty() {
        // A number starts a value only where the label before it has ended (not inside
        // "m1x" or "RawCompass3").
        let after_label = label.is_empty() || label.ends_with([' ', ':', '=', ',', ';', '\t', '|']);
        if let (true, Some((v, n))) = (after_label, leading_number(rest)) {
            let l = label.trim_matches(|c: char| c.is_whitespace() || ":=,;|".contains(c)).to_string();
            if !l.chars().any(char::is_alphabetic) {
                return None;
            }
            out.push((l, v));
            label.clear();
            rest = &rest[n..];
            continue;
        }
        let c = rest.chars().next()?;
        label.push(c);
        rest = &rest[c.len_utf8()..];
    }
    (out.len() >= 3).then_some(out)
}

/// Labels as column names: lower case, blanks as `_`; a bare axis letter after a label
/// that ends in an axis takes its prefix (`mag x: 1, y: 2, z: 3` → `mag_x, mag_y, mag_z`).
fn normalised<'a>(labels: impl Iterator<Item = &'a str>) -> Vec<String> {
    let mut prefix: Option<String> = None;
    labels
        .map(|l| {
            let name: String = l
                .trim()
                .to_lowercase()
                .split(|c: char| c.is_whitespace() || c == '_')
                .filter(|t| !t.is_empty())
                .collect::<Vec<_>>()
                .join("_");
            if ["x", "y", "z"].contains(&name.as_str()) {
                if let Some(p) = &prefix {
                    return format!("{p}_{name}");
                }
            } else if let Some(p) = name.strip_suffix("_x") {
                prefix = Some(p.to_string());
            } else {
                prefix = None;
            }
            name
        })
        .collect()
}

/// The numeric leaves of a JSON object, named by their path (`mag: [1, 2, 3]` gives
/// `mag_x, mag_y, mag_z`; `mag: {x: 1}` gives `mag_x`).
fn json_leaves(line: &str) -> Option<Vec<(String, f64)>> {
    let value: Value = serde_json::from_str(line).ok()?;
    let Value::Object(_) = value else { return None };
    let mut out = Vec::new();
    fn walk(prefix: &str, v: &Value, out: &mut Vec<(String, f64)>) {
        let name = |k: &str| if prefix.is_empty() { k.to_string() } else { format!("{prefix}_{k}") };
        match v {
            Value::Number(n) => {
                if let Some(x) = n.as_f64() {
                    out.push((prefix.to_string(), x));
                }
            }
            Value::Array(a) if a.len() == 3 => {
                for (axis, x) in ["x", "y", "z"].iter().zip(a) {
                    walk(&name(axis), x, out);
                }
            }
            Value::Array(a) => {
                for (k, x) in a.iter().enumerate() {
                    walk(&name(&k.to_string()), x, out);
                }
            }
            Value::Object(m) => {
                for (k, x) in m {
                    walk(&name(k), x, out);
                }
            }
            _ => {}
        }
    }
    walk("", &value, &mut out);
    (!out.is_empty()).then_some(out)
}

/// A serial monitor's time of day before a line: seconds since midnight and the rest.
fn stamped(line: &str) -> Option<(f64, &str)> {
    let (stamp, rest) = line.split_once("->")?;
    let mut parts = stamp.trim().split(':');
    let (h, m, s) = (parts.next()?, parts.next()?, parts.next()?);
    if parts.next().is_some()
        || h.len() > 2
        || m.len() != 2
        || !h.chars().chain(m.chars()).all(|c| c.is_ascii_digit())
    {
        return None;
    }
    let s: f64 = s.parse().ok()?;
    let t = h.parse::<f64>().ok()? * 3600.0 + m.parse::<f64>().ok()? * 60.0 + s;
    Some((t, rest.trim()))
}

/// Seconds since 1970-01-01 of an ISO 8601 date and time (`YYYY-MM-DD`, `T` or a blank,
/// `hh:mm[:ss[.fff]]`, then `Z`, `±hh:mm`, `±hhmm` or nothing for UTC).
pub fn iso_seconds(text: &str) -> Option<f64> {
    let text = text.trim().trim_matches('"');
    let b = text.as_bytes();
    if b.len() < 16 || b[4] != b'-' || b[7] != b'-' || !(b[10] == b'T' || b[10] == b' ') || b[13] != b':' {
        return None;
    }
    let num = |r: core::ops::Range<usize>| -> Option<i64> {
        let t = text.get(r)?;
        t.bytes().all(|c| c.is_ascii_digit()).then(|| t.parse().ok())?
    };
    let (y, mo, d, h, mi) = (num(0..4)?, num(5..7)?, num(8..10)?, num(11..13)?, num(14..16)?);
    if !(1..=12).contains(&mo) || !(1..=31).contains(&d) || h > 23 || mi > 59 {
        return None;
    }
    let mut rest = &text[16..];
    let mut seconds = 0.0;
    if let Some(r) = rest.strip_prefix(':') {
        let end = r.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(r.len());
        seconds = r[..end].parse::<f64>().ok().filter(|s| (0.0..61.0).contains(s))?;
        rest = &r[end..];
    }
    let offset = match rest {
        "" | "Z" | "z" => 0,
        _ => {
            let sign = match rest.as_bytes()[0] {
                b'+' => 1,
                b'-' => -1,
                _ => return None,
            };
            let digits: String = rest[1..].chars().filter(|c| *c != ':').collect();
            if digits.len() != 4 || !digits.bytes().all(|c| c.is_ascii_digit()) {
                return None;
            }
            sign * (digits[..2].parse::<i64>().ok()? * 3600 + digits[2..].parse::<i64>().ok()? * 60)
        }
    };
    // Days from 1970-01-01 (Howard Hinnant's days_from_civil).
    let (y, m) = if mo <= 2 { (y - 1, mo + 9) } else { (y, mo - 3) };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let doy = (153 * m + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    Some((days * 86_400 + h * 3600 + mi * 60 - offset) as f64 + seconds)
}

/// A row whose first field is an ISO 8601 date and time: its seconds and the rest of the
/// row from the delimiter on (for blank-separated rows, the date and the time are the
/// first two fields).
fn dated(line: &str) -> Option<(f64, &str)> {
    let delimiter = [',', ';', '\t'].into_iter().find(|&d| line.contains(d));
    let end = match delimiter {
        Some(d) => line.find(d)?,
        None => {
            let first = line.find(' ')?;
            let second = line[first + 1..].trim_start();
            let start = line.len() - second.len();
            start + second.find(' ').unwrap_or(second.len())
        }
    };
    iso_seconds(&line[..end]).map(|t| (t, &line[end..]))
}

/// The shape of a file from its first lines (comments and blanks already taken out).
pub fn detect(lines: &[&str]) -> Shape {
    let lines: Vec<&str> = lines.iter().copied().filter(|l| !l.is_empty()).collect();
    if lines.is_empty() {
        return Shape::Table;
    }
    let share = |f: &dyn Fn(&str) -> bool| lines.iter().filter(|l| f(l)).count() * 2 >= lines.len();
    if share(&|l| motioncal(l).is_some()) {
        return Shape::MotionCal;
    }
    if share(&|l| l.starts_with('{')) {
        let first = lines.iter().find_map(|l| json_leaves(l));
        if let Some(leaves) = first {
            return Shape::Json(leaves.into_iter().map(|(k, _)| k).collect());
        }
    }
    if share(&|l| dated(l).is_some()) {
        return Shape::Dated;
    }
    if share(&|l| stamped(l).is_some()) {
        let rests: Vec<&str> = lines.iter().filter_map(|l| stamped(l).map(|(_, r)| r)).collect();
        return Shape::Stamped(Box::new(detect(&rests)));
    }
    // Label–value lines: of the label sets seen, the one that names a magnetometer best
    // (sketches print "Accel X: … Y: … Z: …" and "Mag X: …" on lines of their own).
    let sets: Vec<Vec<String>> = lines
        .iter()
        .filter_map(|l| pairs(l))
        .map(|p| normalised(p.iter().map(|(l, _)| l.as_str())))
        .collect();
    if sets.len() * 2 >= lines.len() {
        let mut best: Option<(&Vec<String>, usize)> = None;
        for s in &sets {
            if crate::names::named_columns(s).is_some() {
                let count = sets.iter().filter(|t| *t == s).count();
                if best.is_none_or(|(_, c)| count > c) {
                    best = Some((s, count));
                }
            }
        }
        if let Some((s, _)) = best {
            return Shape::Labelled(s.clone());
        }
        return Shape::Labelled(sets[0].clone());
    }
    Shape::Table
}

/// What comes before a table's rows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Prelude {
    /// Lines (0-based among those given) that are not the table: blanked.
    pub banner: Vec<usize>,
    /// The header's names when they are in a `#` comment (`# Data format: "%int(T),…"`),
    /// and the line they are on.
    pub comment_header: Option<(usize, Vec<String>)>,
    /// A row of units under the header: its line and the units.
    pub units: Option<(usize, Vec<String>)>,
}

fn fields(line: &str) -> Vec<&str> {
    let d = [',', ';', '\t'].into_iter().find(|&d| line.contains(d));
    match d {
        Some(d) => line.split(d).map(str::trim).collect(),
        None => line.split_whitespace().collect(),
    }
}

fn numeric(line: &str) -> bool {
    let f = fields(line);
    f.len() >= 3
        && f.iter().all(|x| x.trim_matches('"').replace(',', ".").parse::<f64>().is_ok() || x.is_empty())
}

/// Units a row under a header may hold.
fn unit_like(f: &str) -> bool {
    let f = f.trim().trim_matches(['"', '[', ']', '(', ')']).to_lowercase();
    const UNITS: [&str; 26] = [
        "s", "ms", "us", "µs", "ns", "ut", "µt", "μt", "nt", "mt", "t", "g", "mg", "gauss", "m/s^2", "m/s²",
        "m/s2", "rad/s", "deg/s", "dps", "°/s", "counts", "lsb", "-", "", "°c",
    ];
    UNITS.contains(&f.as_str()) || f.contains('/')
}

/// The prelude of a table from its first `raw` lines (as in the file, comments kept) and
/// the same lines `clean` (comments and blanks out).
pub fn prelude(raw: &[&str], clean: &[&str]) -> Prelude {
    let mut out = Prelude::default();
    // The first data row: numeric, and the next non-blank lines (up to two) numeric with
    // as many fields.
    let rows: Vec<usize> = (0..clean.len()).filter(|&i| !clean[i].is_empty()).collect();
    let Some(k) = rows.iter().position(|&i| {
        let n = fields(clean[i]).len();
        numeric(clean[i])
            && rows
                .iter()
                .filter(|&&j| j > i)
                .take(2)
                .all(|&j| numeric(clean[j]) && fields(clean[j]).len() == n)
    }) else {
        return out;
    };
    let first = rows[k];
    let width = fields(clean[first]).len();
    let mut before: Vec<usize> = rows[..k].to_vec();
    // A row of units right above the data, under the header.
    if let [.., header, units] = before[..] {
        let u = fields(clean[units]);
        if u.len() == width && fields(clean[header]).len() == width && u.iter().all(|f| unit_like(f)) {
            out.units = Some((units, u.iter().map(|s| s.to_string()).collect()));
            before.pop();
        }
    }
    // The header: the last line before the data with as many fields and no number.
    let header = before.last().copied().filter(|&h| fields(clean[h]).len() == width && !numeric(clean[h]));
    if header.is_some() {
        before.pop();
        out.banner = before;
        return out;
    }
    out.banner = before;
    // No header: a comment line just before the data that names as many columns.
    let comment = (0..first).rev().find(|&i| raw[i].trim_start().starts_with('#'));
    if let Some(c) = comment {
        let text = raw[c].trim_start().trim_start_matches('#').trim();
        // "Data format: …" and the like: the names after a label.
        let text = match text.split_once(':') {
            Some((label, rest)) if !label.contains(',') && fields(rest).len() == width => rest,
            _ => text,
        };
        let names: Vec<String> = fields(text.trim().trim_matches('"'))
            .iter()
            .map(|f| {
                // printf-style "%float(RawCompassX)": the name in the brackets.
                let f = f.trim().trim_matches('"');
                match (f.find('('), f.rfind(')')) {
                    (Some(a), Some(b)) if f.starts_with('%') && b > a => f[a + 1..b].to_string(),
                    _ => f.to_string(),
                }
            })
            .collect();
        if names.len() == width && names.iter().all(|n| !n.is_empty() && n.parse::<f64>().is_err()) {
            out.comment_header = Some((c, names));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header_and_rows(shape: &Shape, lines: &[&str]) -> (Option<Vec<String>>, Vec<Option<String>>) {
        (shape.header(), lines.iter().map(|l| shape.rewrite(l)).collect())
    }

    #[test]
    fn label_value_lines_of_every_common_form_are_read() {
        for (line, names) in [
            ("Mx 144 My -270 Mz 415", ["mx", "my", "mz"]),
            ("Mx: 123 My: -45 Mz: 300", ["mx", "my", "mz"]),
            ("X=123 Y=-45 Z=300", ["x", "y", "z"]),
            ("mag x: 1, y: 2, z: 3", ["mag_x", "mag_y", "mag_z"]),
            ("Mag X: 12.5  Y: -3.25  Z: 40.0  uT", ["mag_x", "mag_y", "mag_z"]),
        ] {
            let shape = detect(&[line, line]);
            assert_eq!(shape, Shape::Labelled(names.iter().map(|s| s.to_string()).collect()), "{line}");
            let row = shape.rewrite(line).unwrap();
            assert_eq!(row.split(',').count(), 3, "{line}: {row}");
        }
        assert_eq!(
            Shape::Labelled(vec!["x".into(), "y".into(), "z".into()]).rewrite("X=1.5 Y=-2 Z=3e2").unwrap(),
            "1.5,-2,300"
        );
    }

    #[test]
    fn a_sketch_printing_each_sensor_on_its_own_line_gives_the_magnetometer() {
        let lines = ["Accel X: 0.1 Y: 0.2 Z: 9.8", "Mag X: 20 Y: -5 Z: 40", "Gyro X: 0 Y: 0 Z: 0"];
        let shape = detect(&lines);
        let (header, rows) = header_and_rows(&shape, &lines);
        assert_eq!(header.unwrap(), ["mag_x", "mag_y", "mag_z"]);
        assert_eq!(rows, [None, Some("20,-5,40".to_string()), None]);
    }

    #[test]
    fn tables_and_dates_are_not_labelled() {
        assert_eq!(detect(&["1,2,3", "4,5,6"]), Shape::Table);
        assert_eq!(detect(&["2024-05-01 12:00:01,1,2,3"]), Shape::Dated);
        assert_eq!(pairs("2024-05-01 12:00:01,1,2,3"), None);
        assert_eq!(pairs("m1x 3 m1y 4"), None);
    }

    #[test]
    fn motioncal_lines_are_read_in_microtesla() {
        let lines = ["Raw:1,2,3,4,5,6,100,-200,300", "Uni:0.1,0.2,9.8,0,0,0,10.5,-20,30"];
        let shape = detect(&lines);
        assert_eq!(shape, Shape::MotionCal);
        let (_, rows) = header_and_rows(&shape, &lines);
        assert_eq!(rows[0].as_deref(), Some("1,2,3,4,5,6,10,-20,30"));
        assert_eq!(rows[1].as_deref(), Some("0.1,0.2,9.8,0,0,0,10.5,-20,30"));
        assert_eq!(shape.rewrite("Cal1:0,0,0"), None);
    }

    #[test]
    fn json_lines_flatten_to_named_columns() {
        let shape = detect(&[r#"{"t": 1.5, "mag": [1, 2, 3]}"#]);
        // The keys in serde_json's order (by name, or as written when another crate of the
        // build asks it to keep the order): the values follow them.
        let Shape::Json(keys) = &shape else { panic!("{shape:?}") };
        let mut sorted = keys.clone();
        sorted.sort();
        assert_eq!(sorted, ["mag_x", "mag_y", "mag_z", "t"]);
        let row = shape.rewrite(r#"{"t": 2, "mag": [4, 5, 6]}"#).unwrap();
        let value =
            |k: &str| row.split(',').nth(keys.iter().position(|x| x == k).unwrap()).unwrap().to_string();
        assert_eq!([value("mag_x"), value("mag_z"), value("t")], ["4", "6", "2"]);
        let flat = detect(&[r#"{"mx": 1, "my": 2, "mz": 3}"#]);
        assert_eq!(flat.header().unwrap(), ["mx", "my", "mz"]);
        assert_eq!(flat.rewrite(r#"{"mx": 1}"#), None);
    }

    #[test]
    fn an_iso_date_and_time_becomes_seconds() {
        assert_eq!(iso_seconds("1970-01-01T00:00:00Z"), Some(0.0));
        assert_eq!(iso_seconds("2000-03-01T00:00:00"), Some(951_868_800.0));
        assert_eq!(iso_seconds("2024-05-01T12:00:00.250+02:00"), Some(1_714_557_600.25));
        assert_eq!(iso_seconds("2024-05-01 10:00"), Some(1_714_557_600.0));
        assert_eq!(iso_seconds("2024-13-01T10:00"), None);
        let shape = detect(&["2024-05-01T12:00:00.000Z,1,2,3", "2024-05-01T12:00:00.100Z,1,2,3"]);
        assert_eq!(shape, Shape::Dated);
        assert_eq!(shape.rewrite("2024-05-01T12:00:00.500Z,4,5,6").as_deref(), Some("1714564800.5,4,5,6"));
        assert_eq!(shape.rewrite("time,mx,my,mz").as_deref(), Some("time,mx,my,mz"));
        assert_eq!(
            detect(&["2024-05-01 12:00:00.5 1 2 3"]).rewrite("2024-05-01 12:00:00.5 1 2 3").as_deref(),
            Some("1714564800.5 1 2 3")
        );
    }

    #[test]
    fn a_serial_monitors_time_becomes_a_column() {
        let shape = detect(&["12:34:56.789 -> 552,-854,3761", "12:34:56.889 -> 560,-850,3760"]);
        assert_eq!(shape, Shape::Stamped(Box::new(Shape::Table)));
        assert_eq!(
            shape.rewrite("12:34:56.789 -> 552,-854,3761").as_deref(),
            Some("45296.789,552,-854,3761")
        );
        assert_eq!(shape.rewrite("00:00:01.000 -> mx,my,mz").as_deref(), Some("t_s,mx,my,mz"));
        let labelled = detect(&["10:00:00.000 -> X: 1 Y: 2 Z: 3"]);
        assert_eq!(labelled.header().unwrap(), ["t_s", "x", "y", "z"]);
        assert_eq!(labelled.rewrite("10:00:00.500 -> X: 1 Y: 2 Z: 3").as_deref(), Some("36000.5,1,2,3"));
    }

    #[test]
    fn a_banner_a_units_row_and_a_comment_header_are_found() {
        let raw = [
            "HMC5883L found!",
            "Starting, please wait",
            "t,mx,my,mz",
            "s,uT,uT,uT",
            "0,1,2,3",
            "1,2,3,4",
            "2,3,4,5",
        ];
        let p = prelude(&raw, &raw);
        assert_eq!(p.banner, [0, 1]);
        assert_eq!(p.units.unwrap().0, 3);
        let raw = [
            r#" # Data format: "%int(ChipTimeUS),%float(RawCompassX),%float(RawCompassY),%float(RawCompassZ)""#,
            "1,2,3,4",
            "5,6,7,8",
            "9,10,11,12",
        ];
        let clean = ["", "1,2,3,4", "5,6,7,8", "9,10,11,12"];
        let p = prelude(&raw, &clean);
        assert_eq!(p.comment_header.unwrap().1, ["ChipTimeUS", "RawCompassX", "RawCompassY", "RawCompassZ"]);
        // A plain table has no prelude.
        let raw = ["x,y,z", "1,2,3", "4,5,6", "7,8,9"];
        assert_eq!(prelude(&raw, &raw), Prelude::default());
    }
}

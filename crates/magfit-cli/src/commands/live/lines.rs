//! How a line of a live stream becomes a sample: MotionCal's `Raw:` and `Uni:` lines,
//! plain numbers, a CSV with a header naming its columns, or the other shapes `fit` reads
//! (label–value lines, JSON lines, a serial monitor's time stamps: `magfit_io::shapes`).

use crate::args::{LiveFormat, Units};
use magfit::nalgebra::Vector3;

/// How a line becomes a sample.
#[derive(Debug, Clone, Default)]
pub struct LineReader {
    format: Option<LiveFormat>,
    /// Columns named by a CSV header.
    columns: Option<[usize; 3]>,
    /// The format of the readings so far (`Auto` once they were of several), and of the
    /// line being read.
    seen: Option<LiveFormat>,
    current: Option<LiveFormat>,
    /// A shape told by the first such line, and the magnetometer's columns of its rows.
    shape: Option<(magfit_io::shapes::Shape, Option<[usize; 3]>)>,
}

/// What a line held.
#[derive(Debug, Clone, PartialEq)]
pub enum Line {
    /// A magnetometer reading, in the stream's units (µT for MotionCal's lines).
    Sample(Vector3<f64>),
    /// A CSV header: its magnetometer columns are used from now on.
    Header,
    /// Blank, or a comment.
    Nothing,
    /// Not a reading, and why.
    Bad(String),
}

impl LineReader {
    /// A line of a shape other than plain numbers or a CSV ([`magfit_io::shapes`]), once
    /// such a line has been seen (`None`: not one).
    fn shaped(&mut self, line: &str) -> Option<Line> {
        use magfit_io::shapes::{self, Shape};
        if self.shape.is_none() && self.format.is_none() {
            let shape = shapes::detect(&[line]);
            if matches!(shape, Shape::Table | Shape::MotionCal) {
                return None;
            }
            let columns = shape.header().and_then(|h| crate::input::named_columns(&h));
            // Labels that name no magnetometer (a sketch's accelerometer line): wait for
            // the line that does.
            if matches!(shape, Shape::Labelled(_)) && columns.is_none() {
                return Some(Line::Nothing);
            }
            self.shape = Some((shape, columns));
        }
        let (shape, columns) = self.shape.as_ref()?;
        // A line of another label set (a sketch's accelerometer line) is not a reading.
        let Some(row) = shape.rewrite(line) else { return Some(Line::Nothing) };
        let v: Vec<f64> = row.split([',', ';', '\t', ' ']).filter_map(|f| f.trim().parse().ok()).collect();
        let pick = match columns {
            Some(c) => c.iter().map(|&i| v.get(i).copied()).collect::<Option<Vec<f64>>>(),
            // Numbers after a time stamp: the reading last, as for plain lines.
            None if v.len() >= 3 => Some(v[v.len() - 3..].to_vec()),
            None => None,
        };
        Some(match pick {
            Some(p) if p.iter().all(|x| x.is_finite()) => Line::Sample(Vector3::new(p[0], p[1], p[2])),
            Some(_) => Line::Bad("a reading is NaN or infinite".into()),
            None if columns.is_none() && shape.header().is_some() => {
                Line::Bad("these lines name no magnetometer x, y, z".into())
            }
            None => Line::Nothing,
        })
    }

    /// A reader of `format` (`None`: told by each line).
    pub fn new(format: Option<LiveFormat>) -> Self {
        LineReader {
            format: format.filter(|f| *f != LiveFormat::Auto),
            columns: None,
            seen: None,
            current: None,
            shape: None,
        }
    }

    /// The units of the readings so far: µT when every one came from MotionCal's lines.
    pub fn units(&self) -> Option<Units> {
        match self.seen {
            Some(LiveFormat::Raw | LiveFormat::Uni) => Some(Units::Microtesla),
            _ => None,
        }
    }

    /// MotionCal's `Raw:` lines are nine integers, the magnetometer last in counts of
    /// 0.1 µT; `Uni:` lines nine numbers, the magnetometer last in µT; a plain line is
    /// three numbers (x, y, z) or more with the reading last (t, x, y, z); a first line of
    /// names is a CSV header whose magnetometer columns are then read.
    pub fn read(&mut self, line: &str) -> Line {
        let read = self.parse(line);
        if let (Line::Sample(_), Some(now)) = (&read, self.current) {
            self.seen = match self.seen {
                None => Some(now),
                Some(k) if k == now => Some(k),
                Some(_) => Some(LiveFormat::Auto),
            };
        }
        read
    }

    fn parse(&mut self, line: &str) -> Line {
        let line = line.trim_matches(|c: char| c.is_whitespace() || c == '\u{feff}');
        if line.is_empty() || line.starts_with('#') {
            return Line::Nothing;
        }
        let tagged = |tag: &str| line.strip_prefix(tag);
        let format = self.format.unwrap_or(if line.starts_with("Raw:") {
            LiveFormat::Raw
        } else if line.starts_with("Uni:") {
            LiveFormat::Uni
        } else if self.columns.is_some() {
            LiveFormat::Csv
        } else {
            LiveFormat::Xyz
        });
        self.current = Some(format);
        let numbers = |text: &str| -> Result<Vec<f64>, String> {
            text.split([',', ';', '\t', ' '])
                .filter(|f| !f.is_empty())
                .map(|f| f.trim().parse::<f64>().map_err(|_| format!("'{f}' is not a number")))
                .collect()
        };
        let finite = |v: Vector3<f64>| {
            if v.iter().all(|x| x.is_finite()) {
                Line::Sample(v)
            } else {
                Line::Bad("a reading is NaN or infinite".into())
            }
        };
        match format {
            LiveFormat::Raw | LiveFormat::Uni => {
                let (tag, scale) = if format == LiveFormat::Raw { ("Raw:", 0.1) } else { ("Uni:", 1.0) };
                let Some(rest) = tagged(tag) else {
                    return Line::Bad(format!("not a {tag} line"));
                };
                match numbers(rest) {
                    Ok(v) if v.len() == 9 => finite(Vector3::new(v[6], v[7], v[8]) * scale),
                    Ok(v) => Line::Bad(format!("{tag} takes 9 fields, got {}", v.len())),
                    Err(e) => Line::Bad(e),
                }
            }
            LiveFormat::Csv | LiveFormat::Xyz | LiveFormat::Auto => {
                let fields: Vec<&str> = line.split([',', ';', '\t', ' ']).filter(|f| !f.is_empty()).collect();
                if let Some(cols) = self.columns {
                    let get =
                        |i: usize| fields.get(i).and_then(|f| f.trim().trim_matches('"').parse::<f64>().ok());
                    return match (get(cols[0]), get(cols[1]), get(cols[2])) {
                        (Some(x), Some(y), Some(z)) => finite(Vector3::new(x, y, z)),
                        _ => Line::Bad("the magnetometer's columns are not numbers here".into()),
                    };
                }
                if let Some(read) = self.shaped(line) {
                    return read;
                }
                match numbers(line) {
                    Ok(v) if v.len() >= 3 => {
                        finite(Vector3::new(v[v.len() - 3], v[v.len() - 2], v[v.len() - 1]))
                    }
                    Ok(v) => Line::Bad(format!("a reading takes 3 numbers, got {}", v.len())),
                    Err(_) if fields.len() >= 3 && self.format != Some(LiveFormat::Xyz) => {
                        let names: Vec<String> =
                            fields.iter().map(|f| f.trim().trim_matches('"').to_string()).collect();
                        match crate::input::named_columns(&names) {
                            Some(cols) => {
                                self.columns = Some(cols);
                                Line::Header
                            }
                            None => Line::Bad("a header without magnetometer x, y, z columns".into()),
                        }
                    }
                    Err(e) => Line::Bad(e),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shapes_fit_reads_are_read_live_too() {
        let mut r = LineReader::new(None);
        assert_eq!(r.read("Accel X: 0.1 Y: 0.2 Z: 9.8"), Line::Nothing);
        assert_eq!(r.read("Mag X: 20 Y: -5 Z: 40"), Line::Sample(Vector3::new(20.0, -5.0, 40.0)));
        assert_eq!(r.read("Mag X: 21 Y: -4 Z: 41"), Line::Sample(Vector3::new(21.0, -4.0, 41.0)));
        let mut r = LineReader::new(None);
        assert_eq!(r.read(r#"{"t": 1, "mag": [1, 2, 3]}"#), Line::Sample(Vector3::new(1.0, 2.0, 3.0)));
        let mut r = LineReader::new(None);
        assert_eq!(
            r.read("12:34:56.789 -> 552,-854,3761"),
            Line::Sample(Vector3::new(552.0, -854.0, 3761.0))
        );
        // Plain lines and MotionCal's are read as before.
        let mut r = LineReader::new(None);
        assert_eq!(r.read("1,2,3"), Line::Sample(Vector3::new(1.0, 2.0, 3.0)));
        assert_eq!(r.read("Uni:0,0,9.8,0,0,0,10,20,30"), Line::Sample(Vector3::new(10.0, 20.0, 30.0)));
    }
}

//! The one place that reads sample files.
//!
//! Comma, tab, semicolon or space separated; header lines detected (any leading line
//! whose first field is not a number); columns chosen by name or 1-based index; `#`
//! comments; CRLF; a UTF-8 byte-order mark; `-` for standard input. Lines are parsed as
//! they are read, so no copy of the text is held.

pub use crate::names::named_columns;
use crate::names::named_triplets;
use crate::source::{io_reason, Source};
use crate::Error as CliError;
use magfit::nalgebra::Vector3;
use rayon::prelude::*;
use std::borrow::Cow;
use std::fs::File;
use std::io::{BufRead, BufReader, Cursor, Read};

/// Largest magnitude accepted for a reading: far beyond any sensor's range in any unit,
/// yet small enough that squares and sums of squares stay finite.
const MAX_VALUE: f64 = 1e15;

/// Files at least this large show a progress bar while being read (on a terminal).
const LARGE_FILE: u64 = 64 << 20;

/// Which three columns hold x, y and z.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Column {
    /// 1-based index.
    Index(usize),
    /// Header name (case-insensitive).
    Name(String),
}

/// Parse a list of `count` columns (names or 1-based indices), e.g. `qw,qx,qy,qz`.
pub fn parse_column_list(spec: &str, count: usize) -> Result<Vec<Column>, String> {
    let parts: Vec<&str> = spec.split(',').map(str::trim).collect();
    if parts.len() != count || parts.iter().any(|p| p.is_empty()) {
        return Err(format!(
            "expected {count} comma-separated columns (names or 1-based indices), got '{spec}'"
        ));
    }
    parts
        .iter()
        .map(|p| match p.parse::<usize>() {
            Ok(0) => Err("column indices start at 1".to_string()),
            Ok(i) => Ok(Column::Index(i)),
            Err(_) => Ok(Column::Name(p.to_string())),
        })
        .collect()
}

/// Parse `A,B,C` (names or 1-based indices).
pub fn parse_columns(spec: &str) -> Result<[Column; 3], String> {
    let parts: Vec<&str> = spec.split(',').map(str::trim).collect();
    if parts.len() != 3 || parts.iter().any(|p| p.is_empty()) {
        return Err(format!("expected three columns like 2,3,4 or mx,my,mz, got '{spec}'"));
    }
    let col = |p: &str| match p.parse::<usize>() {
        Ok(0) => Err("column indices start at 1".to_string()),
        Ok(i) => Ok(Column::Index(i)),
        Err(_) => Ok(Column::Name(p.to_string())),
    };
    Ok([col(parts[0])?, col(parts[1])?, col(parts[2])?])
}

/// Samples read from one source.
#[derive(Debug)]
pub struct Samples {
    /// The name used in messages: the path, or `<stdin>`.
    pub source: String,
    /// The readings.
    pub points: Vec<Vector3<f64>>,
    /// The names of the columns used (from the header, or `column N`).
    pub columns: [String; 3],
    /// Why those columns: named, given, or guessed (and how to choose others).
    pub column_note: String,
    /// The layout the rows were read with, to write them back (`apply`, `clean`).
    pub layout: Layout,
    /// Lines left out with `--skip-bad-lines` (and a partial last line): line number
    /// (1-based) and why.
    pub skipped: Vec<(usize, String)>,
    /// What the reader did that a person should know (lines before the table skipped, a
    /// row of units, a partial last line dropped, the shape the lines were read as).
    pub notes: Vec<String>,
    /// Every reading a whole number (raw counts, most likely).
    pub whole_numbers: bool,
    /// Which magnetometer of several these are (`--instance`).
    pub instance: Option<usize>,
    /// The readings' unit as the file states it — a row of units under the header, or
    /// the columns' names (`mx_uT`, `Magnetometer X (uT)`) — when all three agree: `uT`,
    /// `nT`, `T`, `gauss`, `mG` or `counts`.
    pub units: Option<String>,
}

impl Samples {
    /// One line for people about the lines skipped, if any.
    pub fn skipped_note(&self) -> Option<String> {
        let bad: Vec<&(usize, String)> = self.skipped.iter().filter(|(_, why)| why != PARTIAL).collect();
        let (line, why) = bad.first()?;
        let n = bad.len();
        Some(format!(
            "{}: skipped {n} bad line{} (--skip-bad-lines), the first line {line}: {why}",
            self.source,
            if n == 1 { "" } else { "s" }
        ))
    }
}

/// How the data rows of a file are laid out.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Layout {
    /// The separator: `Some(c)` for `,` `;` or tab, `None` for runs of white space.
    pub delimiter: Option<char>,
    /// 0-based indices of the x, y, z columns.
    pub columns: [usize; 3],
    /// Fields of the first data row.
    pub fields: usize,
    /// The header's names, when there is a header.
    pub header: Option<Vec<String>>,
    /// A column that holds the time (named so, or only increasing over the first rows).
    pub time: Option<usize>,
    /// How the lines were read (a table, or rewritten into one: [`crate::shapes`]).
    pub shape: crate::shapes::Shape,
    /// Lines (1-based) before the table that are not part of it: a banner, a row of units.
    pub blanked: Vec<usize>,
}

impl Layout {
    /// The fields of a data row, as the reader split them.
    pub fn split<'a>(&self, line: &'a str) -> Vec<&'a str> {
        let d = match self.delimiter {
            Some(c) => Delimiter::Char(c),
            None => Delimiter::Whitespace,
        };
        d.fields(line).collect()
    }
}

/// The whole text of `path` (`-` is standard input), for commands that write rows back;
/// a flight log's table ([`crate::logs`]).
pub fn read_text(path: &str) -> Result<(String, Vec<u8>), CliError> {
    let source = Source::from_arg(path);
    Ok((source.name(), source.text()?))
}

/// `reader`, or the table of the flight log it holds and what reading it found.
fn unlog<'a>(
    mut reader: Box<dyn Read + 'a>,
    source: &str,
) -> Result<(Box<dyn Read + 'a>, Vec<String>), CliError> {
    let mut head = Vec::with_capacity(crate::logs::MAGIC_BYTES);
    (&mut reader)
        .take(crate::logs::MAGIC_BYTES as u64)
        .read_to_end(&mut head)
        .map_err(|e| CliError::input(source, None, io_reason(&e)))?;
    let Some(kind) = crate::logs::kind(&head) else {
        return Ok((Box::new(Cursor::new(head).chain(reader)), Vec::new()));
    };
    reader.read_to_end(&mut head).map_err(|e| CliError::input(source, None, io_reason(&e)))?;
    let table = crate::logs::table(&head, kind, source)?;
    Ok((Box::new(Cursor::new(table.text.into_bytes())), table.notes))
}

/// The data rows of a text the reader accepted, in order, without comments and
/// surrounding blanks: one per sample it read (the `skipped` lines left out), rewritten
/// as the reader read them when the file is not a plain table.
pub fn data_rows<'a>(text: &'a [u8], samples: &'a Samples) -> impl Iterator<Item = Cow<'a, str>> + 'a {
    data_lines(text, samples).map(|(_, line)| line)
}

/// [`data_rows`] with each row's line number (1-based).
pub fn data_lines<'a>(
    text: &'a [u8],
    samples: &'a Samples,
) -> impl Iterator<Item = (usize, Cow<'a, str>)> + 'a {
    let mut header = true;
    let layout = &samples.layout;
    let mut skip = samples.skipped.iter().map(|(l, _)| *l).peekable();
    let mut blanked = layout.blanked.iter().copied().peekable();
    text.split(|&b| b == b'\n').enumerate().filter_map(move |(k, raw)| {
        while skip.peek().is_some_and(|&l| l < k + 1) {
            skip.next();
        }
        while blanked.peek().is_some_and(|&l| l < k + 1) {
            blanked.next();
        }
        if skip.peek() == Some(&(k + 1)) || blanked.peek() == Some(&(k + 1)) {
            return None;
        }
        let line = std::str::from_utf8(clean(raw, k == 0)).ok()?;
        if line.is_empty() {
            return None;
        }
        let line: Cow<'a, str> = match &layout.shape {
            crate::shapes::Shape::Table => Cow::Borrowed(line),
            shape => Cow::Owned(shape.rewrite(line)?),
        };
        let first = Delimiter::detect(&line).fields(&line).next()?;
        if header && as_number(first).is_none() {
            return None;
        }
        header = false;
        Some((k + 1, line))
    })
}

/// More columns of the file `samples` were read from, by header name or 1-based index,
/// one value per sample: `None` where the field is empty or `NaN` (a reference lost for a
/// moment). Anything else that is not a number is an error naming its line.
pub fn read_columns(
    samples: &Samples,
    from: &Source,
    columns: &[Column],
) -> Result<Vec<Vec<Option<f64>>>, CliError> {
    let index = |c: &Column| -> Result<usize, CliError> {
        match c {
            Column::Index(i) => Ok(i - 1),
            Column::Name(name) => samples
                .layout
                .header
                .as_ref()
                .and_then(|h| h.iter().position(|n| n.trim_matches('"').eq_ignore_ascii_case(name)))
                .ok_or_else(|| {
                    CliError::input(&samples.source, None, format!("no column named {name:?} in the header"))
                }),
        }
    };
    let wanted: Vec<usize> = columns.iter().map(index).collect::<Result<_, _>>()?;
    let bytes = from.text()?;
    let mut out: Vec<Vec<Option<f64>>> = vec![Vec::with_capacity(samples.points.len()); wanted.len()];
    for (line, row) in data_lines(&bytes, samples) {
        let fields = samples.layout.split(&row);
        for (k, &c) in wanted.iter().enumerate() {
            let text = fields.get(c).map_or("", |f| f.trim().trim_matches('"'));
            let value = if text.is_empty() || text.eq_ignore_ascii_case("nan") {
                None
            } else {
                let v = as_number(text).ok_or_else(|| {
                    CliError::input(
                        &samples.source,
                        Some(line),
                        format!("column {}: {text:?} is not a number", c + 1),
                    )
                })?;
                v.is_finite().then_some(v)
            };
            out[k].push(value);
        }
    }
    if out.first().is_some_and(|c| c.len() != samples.points.len()) {
        return Err(CliError::input(&samples.source, None, "the file changed while it was read".into()));
    }
    Ok(out)
}

/// One magnetometer of a file that holds several.
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    /// Its number: 0, 1, … in the order of its columns, or the instance column's value.
    pub number: usize,
    /// For a person: its columns, or its rows.
    pub label: String,
    /// Its x, y, z columns (0-based), when each magnetometer has columns of its own.
    pub columns: Option<[usize; 3]>,
    /// The instance column (0-based) and its value, when the magnetometers share columns
    /// and take turns in the rows.
    pub only: Option<(usize, i64)>,
}

/// The magnetometers of a file read as `samples` from `from`: several triplets of
/// magnetometer columns (`mag0_x…`, `mag1_x…`), or an instance column (`I`, `instance`)
/// whose small whole values take turns in the rows (ArduPilot's `MAG` rows). Empty for
/// one magnetometer, or when `--columns` chose.
pub fn instances(samples: &Samples, from: &Source) -> Vec<Instance> {
    let Some(header) = &samples.layout.header else { return Vec::new() };
    let triplets = named_triplets(header);
    if let Some(&(best, _)) = triplets.first() {
        let top: Vec<[usize; 3]> = triplets.iter().filter(|(r, _)| *r == best).map(|(_, c)| *c).collect();
        if top.len() >= 2 && top.contains(&samples.layout.columns) {
            return top
                .iter()
                .enumerate()
                .map(|(number, c)| Instance {
                    number,
                    label: format!("{}, {}, {}", header[c[0]], header[c[1]], header[c[2]]),
                    columns: Some(*c),
                    only: None,
                })
                .collect();
        }
    }
    let named = header.iter().position(|h| {
        let h = h.trim().trim_matches('"').to_ascii_lowercase();
        ["i", "instance", "inst", "mag_instance"].contains(&h.as_str())
    });
    let Some(column) = named.filter(|c| !samples.layout.columns.contains(c)) else { return Vec::new() };
    let Ok(values) = read_columns(samples, from, &[Column::Index(column + 1)]) else { return Vec::new() };
    let mut seen: Vec<i64> = Vec::new();
    for v in values[0].iter() {
        match v {
            Some(v) if v.fract() == 0.0 && (0.0..16.0).contains(v) => {
                if !seen.contains(&(*v as i64)) {
                    seen.push(*v as i64);
                }
            }
            _ => return Vec::new(),
        }
    }
    if seen.len() < 2 {
        return Vec::new();
    }
    seen.sort_unstable();
    seen.iter()
        .map(|&v| Instance {
            number: v as usize,
            label: format!("the rows whose {} is {v}", header[column]),
            columns: None,
            only: Some((column, v)),
        })
        .collect()
}

/// The device id of the magnetometer read as `samples` from `from`: the `device_id`
/// column (a flight log's table, [`crate::logs`]) when it holds one whole value.
pub fn device_id(samples: &Samples, from: &Source) -> Option<u64> {
    let header = samples.layout.header.as_ref()?;
    let column = header.iter().position(|h| h.trim_matches('"').eq_ignore_ascii_case("device_id"))?;
    let values = read_columns(samples, from, &[Column::Index(column + 1)]).ok()?;
    let first = (*values[0].first()?)?;
    let whole = first.fract() == 0.0 && first > 0.0 && first < u64::MAX as f64;
    (whole && values[0].iter().all(|v| *v == Some(first))).then_some(first as u64)
}

/// Read the samples of `path` (`-` is standard input).
pub fn read(path: &str, columns: Option<&[Column; 3]>) -> Result<Samples, CliError> {
    read_with(&Source::from_arg(path), columns, false)
}

/// Read the samples of `from`, optionally skipping the data lines that cannot be read
/// (see [`parse_with`]).
pub fn read_with(
    from: &Source,
    columns: Option<&[Column; 3]>,
    skip_bad_lines: bool,
) -> Result<Samples, CliError> {
    read_showing(from, columns, skip_bad_lines, &|file, _| Box::new(file))
}

/// A reader of a file of `size` bytes that may show its progress.
pub type Progress<'a> = &'a dyn Fn(File, u64) -> Box<dyn Read>;

/// [`read_with`], a large file read through `progress` (a progress bar on a terminal).
pub fn read_showing(
    from: &Source,
    columns: Option<&[Column; 3]>,
    skip_bad_lines: bool,
    progress: Progress<'_>,
) -> Result<Samples, CliError> {
    let source = from.name();
    let reader: Box<dyn Read + '_> = match from {
        Source::Stdin => Box::new(std::io::stdin().lock()),
        Source::Bytes { bytes, .. } => Box::new(&bytes[..]),
        Source::File(path) => {
            let file = File::open(path).map_err(|e| CliError::input(&source, None, io_reason(&e)))?;
            let size = file.metadata().map(|m| m.len()).unwrap_or(0);
            // A progress bar only where reading takes a noticeable time (about 1 s per 100 MB).
            if size >= LARGE_FILE {
                progress(file, size)
            } else {
                Box::new(file)
            }
        }
    };
    let (reader, notes) = unlog(reader, &source)?;
    let mut samples = parse_with(BufReader::with_capacity(1 << 16, reader), source, columns, skip_bad_lines)?;
    samples.notes.splice(0..0, notes);
    Ok(samples)
}

/// [`read_with`] of one magnetometer's rows (see [`Instance::only`]).
pub fn read_selected(
    from: &Source,
    columns: Option<&[Column; 3]>,
    skip_bad_lines: bool,
    only: (usize, i64),
) -> Result<Samples, CliError> {
    let source = from.name();
    let reader: Box<dyn Read + '_> = match from {
        Source::Stdin => Box::new(std::io::stdin().lock()),
        Source::Bytes { bytes, .. } => Box::new(&bytes[..]),
        Source::File(path) => {
            Box::new(File::open(path).map_err(|e| CliError::input(&source, None, io_reason(&e)))?)
        }
    };
    let (reader, notes) = unlog(reader, &source)?;
    let mut samples = parse_selected(
        BufReader::with_capacity(1 << 16, reader),
        source,
        columns,
        skip_bad_lines,
        Some(only),
    )?;
    samples.notes.splice(0..0, notes);
    Ok(samples)
}

#[derive(Clone, Copy)]
enum Delimiter {
    Char(char),
    Whitespace,
}

impl Delimiter {
    /// Semicolons first (the CSV of locales that write decimal commas: `-40,3;0,9;…`),
    /// then commas; tabs and spaces alike are white space, so that a tab-separated header
    /// over space-separated rows (or a mix within a row) reads as one layout.
    fn detect(line: &str) -> Self {
        [';', ','].into_iter().find(|&c| line.contains(c)).map_or(Delimiter::Whitespace, Delimiter::Char)
    }

    fn fields(self, line: &str) -> Fields<'_> {
        match self {
            Delimiter::Char(c) => Fields::Char(line.split(c)),
            Delimiter::Whitespace => Fields::Whitespace(line.split_whitespace()),
        }
    }
}

/// The fields of a line, without allocating (this runs once per line).
enum Fields<'a> {
    Char(std::str::Split<'a, char>),
    Whitespace(std::str::SplitWhitespace<'a>),
}

impl<'a> Iterator for Fields<'a> {
    type Item = &'a str;
    fn next(&mut self) -> Option<&'a str> {
        match self {
            Fields::Char(s) => s.next().map(str::trim),
            Fields::Whitespace(s) => s.next(),
        }
    }
}

/// Text per block and blocks per batch of the parallel parse (8 MiB held at most).
const BLOCK: usize = 1 << 20;
const BATCH: usize = 8;

/// A line without its end, comment, surrounding blanks and (on the first line) BOM.
fn clean(line: &[u8], first: bool) -> &[u8] {
    clean_with(line, first, true)
}

/// [`clean`], with `comments` false when the text holds no `#` at all (one search of the
/// block instead of one per line).
fn clean_with(line: &[u8], first: bool, comments: bool) -> &[u8] {
    let mut line = line;
    if first {
        line = line.strip_prefix(b"\xef\xbb\xbf".as_slice()).unwrap_or(line);
    }
    if comments {
        if let Some(hash) = memchr::memchr(b'#', line) {
            line = &line[..hash];
        }
    }
    line.trim_ascii()
}

/// The readings of one block of whole lines, or the first problem (line 1-based within it).
#[derive(Default)]
struct Block {
    points: Vec<Vector3<f64>>,
    lines: usize,
    error: Option<(usize, String)>,
    /// Lines skipped (1-based within the block) when bad lines are skipped.
    skipped: Vec<(usize, String)>,
}

#[cfg(test)]
fn parse_block(text: &[u8], row: &RowParser, skip: bool) -> Block {
    let mut block = Block { points: Vec::new(), lines: 0, error: None, skipped: Vec::new() };
    parse_block_into(text, row, skip, &mut block);
    block
}

/// [`parse_block`] into `block`, whose points' capacity is used again (it is empty).
fn parse_block_into(text: &[u8], row: &RowParser, skip: bool, block: &mut Block) {
    block.points.reserve(text.len() / 24);
    block.lines = 0;
    // What holds for the whole block need not be asked of each line: both searches run at
    // vector speed over the block, where per line they cost a call each.
    let comments = memchr::memchr(b'#', text).is_some();
    let ascii = text.is_ascii();
    let scan = match row.delimiter {
        Delimiter::Char(c) if c.is_ascii() && ascii && !comments => Some(c as u8),
        _ => None,
    };
    let mut start = 0;
    while start < text.len() {
        // The common row read straight from the block, its line end found on the way;
        // anything else line by line.
        if let Some((v, next)) = scan.and_then(|d| row.scan(text, start, d)) {
            block.lines += 1;
            block.points.push(Vector3::from(v));
            start = next;
            continue;
        }
        let end = memchr::memchr(b'\n', &text[start..]).map_or(text.len(), |i| start + i + 1);
        block.lines += 1;
        if !line(block, clean_with(&text[start..end], false, comments), row, ascii, skip) {
            return;
        }
        start = end;
    }
}

/// One line of a block read into it, or its problem: `false` when that ends the block.
fn line(block: &mut Block, line: &[u8], row: &RowParser, ascii: bool, skip: bool) -> bool {
    if line.is_empty() {
        return true;
    }
    let quick = if ascii || line.is_ascii() { row.plain(line) } else { None };
    match quick.map_or_else(|| row.careful(line), Ok) {
        Ok(v) => block.points.push(Vector3::from(v)),
        Err(message) if skip => block.skipped.push((block.lines, message)),
        Err(message) => {
            block.error = Some((block.lines, message));
            return false;
        }
    }
    true
}

/// The number `text` starts with and its length: [`decimal`] for the common form, else
/// `fast_float2::parse_partial` (exponents, long mantissas, `inf`, …).
#[inline]
fn number(text: &[u8]) -> Option<(f64, usize)> {
    decimal(text).or_else(|| fast_float2::parse_partial::<f64, _>(text).ok())
}

/// The plain decimal `[+-]digits[.digits]` of at most 15 digits that `text` starts with
/// (not followed by an exponent), exactly: its digits as an integer `m < 10¹⁵ < 2⁵³` and
/// `10^f` are both exact in binary, so `m / 10^f` rounds once, correctly (Clinger 1990,
/// the fast path every correct parser takes first). `None` for anything else.
#[inline]
fn decimal(text: &[u8]) -> Option<(f64, usize)> {
    const POWERS: [f64; 16] =
        [1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15];
    let (negative, mut at) = match text.first() {
        Some(b'-') => (true, 1),
        Some(b'+') => (false, 1),
        _ => (false, 0),
    };
    let mut mantissa: u64 = 0;
    let mut digits = 0;
    let mut fraction = 0;
    let mut point = false;
    while let Some(&b) = text.get(at) {
        if b.is_ascii_digit() {
            if digits == 15 {
                return None;
            }
            mantissa = mantissa * 10 + u64::from(b - b'0');
            digits += 1;
            fraction += usize::from(point);
        } else if b == b'.' && !point {
            point = true;
        } else {
            break;
        }
        at += 1;
    }
    if digits == 0 || matches!(text.get(at), Some(b'e' | b'E')) {
        return None;
    }
    let x = mantissa as f64 / POWERS[fraction];
    Some((if negative { -x } else { x }, at))
}

/// Decodes the chosen columns of a data row.
#[derive(Clone, Copy)]
struct RowParser {
    delimiter: Delimiter,
    columns: [usize; 3],
}

impl RowParser {
    fn parse(&self, line: &[u8]) -> Result<[f64; 3], String> {
        match line.is_ascii().then(|| self.plain(line)).flatten() {
            Some(v) => Ok(v),
            None => self.careful(line),
        }
    }

    /// The common row quickly, on bytes: ASCII (the caller has checked), plain numbers in
    /// range. `None` for anything else — quotes, decimal commas, too few fields, a value
    /// that is not a number or not finite — which [`RowParser::careful`] then reads, or
    /// names the problem of. Both accept the same rows and give the same numbers (tested).
    fn plain(&self, line: &[u8]) -> Option<[f64; 3]> {
        match self.delimiter {
            // A line holds no line end: the block's scan reads it to its end.
            Delimiter::Char(c) if c.is_ascii() => self.scan(line, 0, c as u8).map(|(v, _)| v),
            Delimiter::Char(_) => None,
            Delimiter::Whitespace => self.plain_whitespace(line),
        }
    }

    /// The row starting at `text[start]`, read in place from ASCII text without comments,
    /// fields separated by `d`: the row's values and where the next line starts, or `None`
    /// for anything else (a blank line, too few fields, a value that is not a plain number,
    /// …), which is then read line by line. Each wanted number is read where it starts
    /// ([`number`]) and must be followed by blanks and the delimiter or the line's end; an
    /// unwanted field is skipped to its delimiter.
    fn scan(&self, text: &[u8], start: usize, d: u8) -> Option<([f64; 3], usize)> {
        let blank = |b: u8| b.is_ascii_whitespace() && b != b'\n';
        let last = self.columns.iter().copied().max().unwrap_or(0);
        let n = text.len();
        let mut v = [0.0f64; 3];
        let mut at = start;
        for i in 0..=last {
            if self.columns.contains(&i) {
                while at < n && blank(text[at]) {
                    at += 1;
                }
                let (x, used) = number(&text[at..])?;
                if used == 0 || !(x.is_finite() && x.abs() <= MAX_VALUE) {
                    return None;
                }
                at += used;
                while at < n && blank(text[at]) {
                    at += 1;
                }
                for (k, &col) in self.columns.iter().enumerate() {
                    if col == i {
                        v[k] = x;
                    }
                }
            } else {
                while at < n && text[at] != d && text[at] != b'\n' {
                    at += 1;
                }
            }
            if at == n || text[at] == b'\n' {
                return (i == last).then_some((v, (at + 1).min(n)));
            }
            if text[at] != d {
                return None;
            }
            at += 1;
        }
        let end = memchr::memchr(b'\n', &text[at..]).map_or(n, |k| at + k + 1);
        Some((v, end))
    }

    /// [`RowParser::plain`] of a row of fields separated by white space.
    fn plain_whitespace(&self, line: &[u8]) -> Option<[f64; 3]> {
        let last = self.columns.iter().copied().max().unwrap_or(0);
        let mut v = [0.0f64; 3];
        let mut i = 0;
        let fields = line.split(|b| b.is_ascii_whitespace()).filter(|f| !f.is_empty());
        for (k, field) in fields.enumerate().take(last + 1) {
            for (slot, &c) in self.columns.iter().enumerate() {
                if c == k {
                    let x: f64 = fast_float2::parse(field).ok()?;
                    if !(x.is_finite() && x.abs() <= MAX_VALUE) {
                        return None;
                    }
                    v[slot] = x;
                }
            }
            i = k + 1;
        }
        (i > last).then_some(v)
    }

    fn careful(&self, line: &[u8]) -> Result<[f64; 3], String> {
        let line = std::str::from_utf8(line).map_err(|_| "not valid UTF-8 text".to_string())?;
        let last = self.columns.iter().copied().max().unwrap_or(0);
        let mut v = [0.0f64; 3];
        let mut count = 0;
        let mut fields = self.delimiter.fields(line);
        for (i, field) in fields.by_ref().enumerate().take(last + 1) {
            count = i + 1;
            for (k, &c) in self.columns.iter().enumerate() {
                if c == i {
                    v[k] = value(field, c)?;
                }
            }
        }
        if count <= last {
            let found = count + fields.count();
            return Err(format!("expected at least {} fields, found {found}", last + 1));
        }
        Ok(v)
    }
}

/// A field as a number, a decimal comma allowed: whether it is one, for the layout.
fn as_number(field: &str) -> Option<f64> {
    let field = unquote(field);
    field.parse().ok().or_else(|| {
        (field.contains(',') && !field.contains('.'))
            .then(|| field.replacen(',', ".", 1).parse().ok())
            .flatten()
    })
}

/// One reading from a field (0-based column `c`), checked.
fn value(field: &str, c: usize) -> Result<f64, String> {
    let field = unquote(field);
    let value: f64 = match field.parse() {
        Ok(v) => v,
        // A decimal comma (`-40,3`), as semicolon-separated files from such locales write.
        Err(_) if field.contains(',') && !field.contains('.') => field
            .replacen(',', ".", 1)
            .parse()
            .map_err(|_| format!("column {}: '{field}' is not a number", c + 1))?,
        Err(_) => return Err(format!("column {}: '{field}' is not a number", c + 1)),
    };
    if !value.is_finite() {
        return Err(format!("column {}: value '{field}' is not finite", c + 1));
    }
    if value.abs() > MAX_VALUE {
        return Err(format!("column {}: value {field} is out of range (|value| > {MAX_VALUE:e})", c + 1));
    }
    Ok(value)
}

fn unquote(s: &str) -> &str {
    match s.as_bytes() {
        [b'"' | b' ' | b'\t', ..] | [.., b'"' | b' ' | b'\t'] => s.trim().trim_matches('"').trim(),
        _ => s,
    }
}

/// The next [`BLOCK`] bytes of `reader` and the rest of their last line into `block`
/// (empty at the end), read straight into it: a `BufReader` hands reads this large to the
/// file without copying them through its own buffer.
fn fill_block<R: BufRead>(reader: &mut R, block: &mut Vec<u8>) -> std::io::Result<()> {
    // Resized, not cleared: only a shorter last block's tail is ever zeroed again.
    block.resize(BLOCK, 0);
    let mut got = 0;
    while got < BLOCK {
        match reader.read(&mut block[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    block.truncate(got);
    if got == BLOCK {
        reader.read_until(b'\n', block)?;
    }
    Ok(())
}

/// Parse samples from a reader; `source` names it in messages.
pub fn parse<R: BufRead>(
    reader: R,
    source: String,
    columns: Option<&[Column; 3]>,
) -> Result<Samples, CliError> {
    parse_with(reader, source, columns, false)
}

/// Lines read before the shape of a file is decided.
const SNIFF_LINES: usize = 64;

/// Why a partial last line was left out.
pub const PARTIAL: &str = "a partial last line (the recording was cut off): left out";

/// What the reader of a table is told besides the text.
#[derive(Default)]
struct Prepared {
    /// The header, when the lines were rewritten (their own is gone).
    header: Option<Vec<String>>,
    shape: crate::shapes::Shape,
    blanked: Vec<usize>,
    notes: Vec<String>,
    /// A row of units under the header, one per column.
    units: Option<Vec<String>>,
}

/// [`parse`], with `skip_bad_lines`: a data line that cannot be read is counted in
/// [`Samples::skipped`] instead of ending the read.
///
/// The first lines tell the shape ([`crate::shapes::detect`]): a table is read as it
/// comes (after its prelude: a banner blanked, names from a comment, a row of units
/// read as units); any other shape is read whole and rewritten into a table, line for
/// line.
pub fn parse_with<R: BufRead>(
    reader: R,
    source: String,
    columns: Option<&[Column; 3]>,
    skip_bad_lines: bool,
) -> Result<Samples, CliError> {
    parse_selected(reader, source, columns, skip_bad_lines, None)
}

/// [`parse_with`] of the rows whose 0-based column `only.0` holds `only.1` (one
/// magnetometer's rows: [`instances`]).
pub fn parse_selected<R: BufRead>(
    mut reader: R,
    source: String,
    columns: Option<&[Column; 3]>,
    skip_bad_lines: bool,
    only: Option<(usize, i64)>,
) -> Result<Samples, CliError> {
    use crate::shapes::{self, Shape};
    let mut head = Vec::new();
    for number in 1..=SNIFF_LINES {
        let read = reader
            .read_until(b'\n', &mut head)
            .map_err(|e| CliError::input(&source, Some(number), format!("read failed: {e}")))?;
        if read == 0 {
            break;
        }
    }
    // Text that is not UTF-8 is the table reader's to name.
    let Ok(text) = std::str::from_utf8(&head) else {
        return parse_table(
            Cursor::new(head).chain(reader),
            source,
            columns,
            skip_bad_lines,
            Prepared::default(),
        );
    };
    let raw: Vec<&str> = text.split('\n').collect();
    let cleaned: Vec<&str> = raw
        .iter()
        .enumerate()
        .map(|(k, l)| std::str::from_utf8(clean(l.as_bytes(), k == 0)).unwrap_or(""))
        .collect();
    let shape = shapes::detect(&cleaned);
    if shape == Shape::Table && only.is_none() {
        let prelude = shapes::prelude(&raw, &cleaned);
        if prelude == shapes::Prelude::default() {
            return parse_table(
                Cursor::new(head).chain(reader),
                source,
                columns,
                skip_bad_lines,
                Prepared::default(),
            );
        }
        let mut lines: Vec<String> = raw.iter().map(|l| l.to_string()).collect();
        let mut prepared = Prepared::default();
        if let Some(&first) = prelude.banner.first() {
            prepared.notes.push(format!(
                "{} line{} before the table left out (line {}: {:?})",
                prelude.banner.len(),
                if prelude.banner.len() == 1 { "" } else { "s" },
                first + 1,
                cleaned[first]
            ));
        }
        for &b in &prelude.banner {
            lines[b].clear();
            prepared.blanked.push(b + 1);
        }
        if let Some((u, units)) = &prelude.units {
            prepared.notes.push(format!("line {} read as the columns' units: {}", u + 1, units.join(", ")));
            prepared.units = Some(units.clone());
            lines[*u].clear();
            prepared.blanked.push(u + 1);
        }
        if let Some((c, names)) = &prelude.comment_header {
            let data = cleaned.iter().find(|l| !l.is_empty()).copied().unwrap_or("");
            let delimiter = [',', ';', '\t'].into_iter().find(|&d| data.contains(d)).unwrap_or(' ');
            prepared.notes.push(format!("the columns' names read from the comment on line {}", c + 1));
            lines[*c] = names.join(&delimiter.to_string());
        }
        prepared.blanked.sort_unstable();
        let head = lines.join("\n").into_bytes();
        return parse_table(Cursor::new(head).chain(reader), source, columns, skip_bad_lines, prepared);
    }
    // One magnetometer's rows of a table: its prelude blanked first, as the table's own
    // reader would.
    let blank: Vec<usize> = match (&shape, only) {
        (Shape::Table, Some(_)) => {
            let p = shapes::prelude(&raw, &cleaned);
            p.banner.iter().copied().chain(p.units.map(|(u, _)| u)).collect()
        }
        _ => Vec::new(),
    };
    reader.read_to_end(&mut head).map_err(|e| CliError::input(&source, None, format!("read failed: {e}")))?;
    let text = std::str::from_utf8(&head).map_err(|e| {
        let line = head[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count() + 1;
        CliError::input(&source, Some(line), "not valid UTF-8 text".to_string())
    })?;
    let shape = match only {
        Some((column, value)) => Shape::Only { column, value, inner: Box::new(shape) },
        None => shape,
    };
    let mut others = 0usize;
    let rewritten: Vec<String> = text
        .split('\n')
        .enumerate()
        .map(|(k, l)| {
            if blank.contains(&k) {
                return String::new();
            }
            let line = std::str::from_utf8(clean(l.as_bytes(), k == 0)).unwrap_or("");
            match (line.is_empty(), shape.rewrite(line)) {
                (true, _) => String::new(),
                (false, Some(row)) => row,
                (false, None) => {
                    others += 1;
                    String::new()
                }
            }
        })
        .collect();
    let mut prepared = Prepared {
        header: shape.header(),
        blanked: blank.iter().map(|k| k + 1).collect(),
        ..Prepared::default()
    };
    if others > 0 && only.is_none() {
        prepared.notes.push(format!(
            "{others} line{} that {} not a reading of this shape left out",
            if others == 1 { "" } else { "s" },
            if others == 1 { "is" } else { "are" }
        ));
    }
    prepared.shape = shape;
    parse_table(Cursor::new(rewritten.join("\n").into_bytes()), source, columns, skip_bad_lines, prepared)
}

/// The table reader.
fn parse_table<R: BufRead>(
    mut reader: R,
    source: String,
    columns: Option<&[Column; 3]>,
    skip_bad_lines: bool,
    prepared: Prepared,
) -> Result<Samples, CliError> {
    let Prepared { header: preset, shape, blanked, mut notes, units: unit_row } = prepared;
    let mut skipped: Vec<(usize, String)> = Vec::new();
    let err = |line: usize, msg: String| CliError::input(&source, Some(line), msg);
    let mut bytes = Vec::new();
    let mut number = 0usize;
    let mut delimiter = None;
    let mut header: Option<(usize, Vec<String>)> = preset.map(|h| (0, h));
    let mut names: [String; 3] = Default::default();
    let mut points = Vec::new();
    // The header and the first data rows, line by line: the column choice looks at
    // several rows, to tell a time or sequence column (only increasing) from a reading.
    let mut first_rows: Vec<(usize, String)> = Vec::new();
    let mut note = String::new();
    let mut layout = Layout::default();
    // Whether the last line read ended with its newline (a recording cut off mid-line
    // does not).
    let mut ended = true;
    let row = loop {
        bytes.clear();
        let read = reader
            .read_until(b'\n', &mut bytes)
            .map_err(|e| CliError::input(&source, Some(number + 1), format!("read failed: {e}")))?;
        if read > 0 {
            ended = bytes.ends_with(b"\n");
            number += 1;
            let line = clean(&bytes, number == 1);
            if line.is_empty() {
                continue;
            }
            let text =
                std::str::from_utf8(line).map_err(|_| err(number, "not valid UTF-8 text".to_string()))?;
            let delim = *delimiter.get_or_insert_with(|| Delimiter::detect(text));
            let fields: Vec<&str> = delim.fields(text).collect();
            // A line of whitespace the trim does not know (a vertical tab, say) is blank.
            let Some(first) = fields.first() else { continue };
            if first_rows.is_empty() && as_number(first).is_none() {
                header = Some((number, fields.iter().map(|f| unquote(f).to_string()).collect()));
                continue;
            }
            first_rows.push((number, text.to_string()));
            if first_rows.len() < CHOICE_ROWS {
                continue;
            }
        }
        if first_rows.is_empty() {
            break None;
        }
        let delim = delimiter.unwrap_or(Delimiter::Whitespace);
        let rows: Vec<Vec<&str>> = first_rows.iter().map(|(_, t)| delim.fields(t).collect()).collect();
        let (cols, why) = choose_columns(columns, header.as_ref(), &rows).map_err(|m| match &header {
            Some((l, _)) if columns.is_some() => err(*l, m),
            _ => err(first_rows[0].0, m),
        })?;
        note = why;
        names = cols.map(|c| match &header {
            Some((_, h)) if h.len() > c && !h[c].is_empty() => h[c].clone(),
            _ => format!("column {}", c + 1),
        });
        layout = Layout {
            delimiter: match delim {
                Delimiter::Char(c) => Some(c),
                Delimiter::Whitespace => None,
            },
            columns: cols,
            fields: rows[0].len(),
            header: header.as_ref().map(|(_, h)| h.clone()),
            time: time_column(header.as_ref().map(|(_, h)| h.as_slice()), &rows, &cols),
            shape: shape.clone(),
            blanked: blanked.clone(),
        };
        let row = RowParser { delimiter: delim, columns: cols };
        let last = first_rows.len() - 1;
        for (k, (line, text)) in first_rows.iter().enumerate() {
            match row.parse(text.as_bytes()) {
                Ok(v) => points.push(Vector3::from(v)),
                Err(_) if read == 0 && !ended && k == last && k > 0 => {
                    skipped.push((*line, PARTIAL.to_string()))
                }
                Err(m) if skip_bad_lines => skipped.push((*line, m)),
                Err(m) => return Err(err(*line, m)),
            }
        }
        if read == 0 {
            break None;
        }
        break Some(row);
    };
    // The rest in blocks of whole lines, parsed in parallel and joined in order, so that
    // at most a batch of blocks of text is ever held.
    if let Some(row) = row {
        let mut done = false;
        // The text buffers are kept from batch to batch: fresh ones cost a page fault per
        // 4 KiB each time.
        let mut buffers: Vec<Vec<u8>> = Vec::new();
        let mut blocks: Vec<Block> = Vec::new();
        while !done {
            let mut filled = 0;
            while filled < BATCH {
                if buffers.len() == filled {
                    buffers.push(Vec::with_capacity(BLOCK + 256));
                }
                let block = &mut buffers[filled];
                fill_block(&mut reader, block)
                    .map_err(|e| CliError::input(&source, Some(number + 1), format!("read failed: {e}")))?;
                if block.is_empty() {
                    done = true;
                    break;
                }
                filled += 1;
            }
            // The blocks' point lists too are kept, emptied into the samples each time.
            blocks.resize_with(filled.max(blocks.len()), Block::default);
            buffers[..filled]
                .par_iter()
                .zip(blocks[..filled].par_iter_mut())
                .for_each(|(b, block)| parse_block_into(b, &row, skip_bad_lines, block));
            for (k, block) in blocks[..filled].iter_mut().enumerate() {
                if let Some((line, message)) = block.error.take() {
                    // The last line of the input, cut off: left out, with a note.
                    let text = buffers[k].trim_ascii_end();
                    let last_line = memchr::memchr_iter(b'\n', text).count() + 1;
                    let cut = !buffers[k].ends_with(b"\n");
                    if done && cut && k + 1 == filled && line == last_line && !points.is_empty() {
                        skipped.push((number + line, PARTIAL.to_string()));
                        number += block.lines;
                        points.append(&mut block.points);
                        continue;
                    }
                    return Err(err(number + line, message));
                }
                skipped.extend(block.skipped.drain(..).map(|(l, m)| (number + l, m)));
                points.append(&mut block.points);
                number += block.lines;
            }
        }
    }
    if points.is_empty() {
        let msg = if header.is_some() { "header only, no samples" } else { "empty file, no samples" };
        return Err(CliError::input(&source, None, msg.to_string()));
    }
    // What the doubling growth left spare (up to a third on a million samples).
    points.shrink_to_fit();
    if let Some((line, _)) = skipped.iter().find(|(_, why)| why == PARTIAL) {
        notes.push(format!("line {line}: {PARTIAL}"));
    }
    if let Some(d) = layout.shape.describe() {
        note = format!("{note}; read as {d}");
    }
    let whole_numbers = points.iter().all(|p| p.iter().all(|x| x.fract() == 0.0));
    let units = {
        let of = |c: usize| match &unit_row {
            Some(row) => row.get(c).and_then(|u| unit_name(u)),
            None => layout.header.as_ref().and_then(|h| h.get(c)).and_then(|n| unit_in_name(n)),
        };
        let [a, b, c] = layout.columns.map(of);
        (a.is_some() && a == b && b == c).then(|| a.unwrap_or_default().to_string())
    };
    Ok(Samples {
        source,
        points,
        columns: names,
        column_note: note,
        layout,
        skipped,
        notes,
        whole_numbers,
        instance: None,
        units,
    })
}

/// The column holding the time, if any: the first named so (`t`, `t_s`, or with `time`
/// in its name) that rises over the first rows, else the first numeric column that only
/// increases over them.
fn time_column(header: Option<&[String]>, rows: &[Vec<&str>], chosen: &[usize; 3]) -> Option<usize> {
    let free = |i: &usize| !chosen.contains(i);
    // Over the first rows: never decreasing and not constant (a time may repeat a value).
    if let Some(h) = header {
        let named = (0..h.len()).filter(free).find(|&i| {
            let n = h[i].to_lowercase();
            let n = n.trim_start_matches('%');
            (n == "t" || n == "t_s" || n.contains("time")) && time_like(rows, i, true)
        });
        if named.is_some() {
            return named;
        }
    }
    let first = (0..rows[0].len()).find(|&i| rows[0].get(i).is_some_and(|f| as_number(f).is_some()));
    (0..rows[0].len()).filter(free).find(|&i| time_like(rows, i, first == Some(i)))
}

/// A unit as magfit names it (`uT`, `nT`, `T`, `gauss`, `mG`, `counts`), from how a file
/// writes it.
fn unit_name(text: &str) -> Option<&'static str> {
    let t = text.trim().trim_matches(['"', '[', ']', '(', ')']);
    Some(match t.to_lowercase().as_str() {
        "ut" | "µt" | "μt" | "microtesla" => "uT",
        "nt" | "nanotesla" => "nT",
        "t" | "tesla" => "T",
        "g" | "gauss" | "ga" => "gauss",
        "mg" | "milligauss" | "mgauss" => "mG",
        "counts" | "lsb" | "raw" => "counts",
        _ => return None,
    })
}

/// The unit a column's name states: in brackets (`Magnetometer X (uT)`) or as its last
/// part (`mx_uT`).
fn unit_in_name(name: &str) -> Option<&'static str> {
    if let (Some(a), Some(b)) = (name.rfind(['(', '[']), name.rfind([')', ']'])) {
        if b > a {
            return unit_name(&name[a + 1..b]);
        }
    }
    let last = name.rsplit(['_', ' ', '.']).next()?;
    (last.len() < name.len()).then(|| unit_name(last)).flatten()
}

/// What one g reads in the units of an accelerometer whose median magnitude is `m`.
fn one_g(m: f64) -> Option<&'static str> {
    const G: [(f64, &str); 9] = [
        (9.80665, "9.81 m/s²"),
        (1.0, "1 g"),
        (1000.0, "1000 mg"),
        (16384.0, "16384 counts"),
        (8192.0, "8192 counts"),
        (4096.0, "4096 counts"),
        (2048.0, "2048 counts"),
        (1024.0, "1024 counts"),
        (256.0, "256 counts"),
    ];
    G.iter().find(|(g, _)| (m / g - 1.0).abs() < 0.05).map(|(_, name)| *name)
}

/// The magnitudes of `cols` over `rows`, sorted.
fn magnitudes(rows: &[Vec<&str>], cols: &[usize]) -> Vec<f64> {
    let mut m: Vec<f64> = rows
        .iter()
        .filter_map(|r| {
            let v: Option<Vec<f64>> = cols.iter().map(|&c| as_number(r.get(c)?)).collect();
            v.map(|v| v.iter().map(|x| x * x).sum::<f64>().sqrt())
        })
        .collect();
    m.sort_by(f64::total_cmp);
    m
}

fn one_g_of(rows: &[Vec<&str>], cols: &[usize]) -> Option<&'static str> {
    let m = magnitudes(rows, cols);
    one_g(*m.get(m.len() / 2)?)
}

/// Whether `cols` read like an accelerometer: a median magnitude of one g in some unit,
/// its middle half within 30 % (a hand turning the sensor adds to gravity now and then).
fn accelerometer_like(rows: &[Vec<&str>], cols: &[usize]) -> bool {
    let m = magnitudes(rows, cols);
    let Some(&median) = m.get(m.len() / 2) else { return false };
    m.len() >= 3 && one_g(median).is_some() && (m[3 * m.len() / 4] - m[m.len() / 4]) / median < 0.3
}

/// Whether column `i` reads as a time over `rows`: strictly increasing, or, for the
/// `first` numeric column, never decreasing and not constant (a clock of whole seconds
/// repeats its value; a reading that only rises over a few rows does not count unless it
/// is first).
fn time_like(rows: &[Vec<&str>], i: usize, first: bool) -> bool {
    let v: Vec<f64> = rows.iter().filter_map(|r| as_number(r.get(i)?)).collect();
    v.len() >= 3
        && v.len() == rows.len()
        && if first {
            v.windows(2).all(|w| w[1] >= w[0]) && v[v.len() - 1] > v[0]
        } else {
            v.windows(2).all(|w| w[1] > w[0])
        }
}

/// Data rows the column choice looks at.
const CHOICE_ROWS: usize = 32;

/// 0-based indices of the x, y, z columns, and why they were chosen.
fn choose_columns(
    spec: Option<&[Column; 3]>,
    header: Option<&(usize, Vec<String>)>,
    rows: &[Vec<&str>],
) -> Result<([usize; 3], String), String> {
    let first_row = &rows[0];
    let find = |name: &str| -> Result<usize, String> {
        let (_, h) =
            header.ok_or_else(|| format!("column '{name}' given by name, but the file has no header"))?;
        h.iter()
            .position(|c| c.eq_ignore_ascii_case(name))
            .ok_or_else(|| format!("no column named '{name}' (header: {})", h.join(", ")))
    };
    if let Some(spec) = spec {
        let mut out = [0; 3];
        for (o, c) in out.iter_mut().zip(spec) {
            *o = match c {
                Column::Index(i) if *i > first_row.len() => {
                    return Err(format!("column {i} requested, but rows have {} fields", first_row.len()))
                }
                Column::Index(i) => i - 1,
                Column::Name(n) => find(n)?,
            };
        }
        return Ok((out, "as given by --columns".to_string()));
    }
    if let Some(cols) = header.and_then(|(_, h)| named_columns(h)) {
        return Ok((cols, "chosen by their names".to_string()));
    }
    let numeric: Vec<usize> = (0..first_row.len()).filter(|&i| as_number(first_row[i]).is_some()).collect();
    // A column that only increases over the first rows is a time or a sequence number; so
    // is a first column that never decreases (whole seconds, several rows in each).
    let increasing = |i: usize| time_like(rows, i, numeric.first() == Some(&i));
    let (skipped, readings): (Vec<usize>, Vec<usize>) = numeric.iter().partition(|&&i| increasing(i));
    let mut why = match &skipped[..] {
        [] => String::from("the first three numeric columns"),
        s => format!(
            "the first three numeric columns that do not only increase (skipped {}: a time or sequence number)",
            s.iter().map(|i| format!("column {}", i + 1)).collect::<Vec<_>>().join(", ")
        ),
    };
    // A headerless IMU log: an accelerometer's columns first (|a| one g, steady), the
    // magnetometer's last of three or two triples, or next after it.
    let mut readings = readings;
    if header.is_none() && readings.len() >= 6 && accelerometer_like(rows, &readings[..3]) {
        let from = if readings.len() <= 9 && readings.len() % 3 == 0 { readings.len() - 3 } else { 3 };
        why = format!(
            "columns {}–{} look like an accelerometer's (|a| steady at {}): the magnetometer taken as columns \
             {}–{}{}",
            readings[0] + 1,
            readings[2] + 1,
            one_g_of(rows, &readings[..3]).unwrap_or_default(),
            readings[from] + 1,
            readings[from + 2] + 1,
            if skipped.is_empty() { String::new() } else { format!(" ({})", why) }
        );
        if readings.len() - from > 3 || from > 3 {
            why.push_str("; set --columns A,B,C to choose others");
        }
        readings.drain(..from);
    } else if readings.len() > 3 {
        why.push_str(&format!(
            "; a guess among {} numeric columns: set --columns A,B,C to choose others",
            readings.len()
        ));
    }
    match readings[..] {
        [a, b, c, ..] => Ok(([a, b, c], why)),
        _ => Err(format!(
            "need three numeric columns that are readings, found {}{}",
            readings.len(),
            if skipped.is_empty() {
                String::new()
            } else {
                format!(" (and {} only increasing)", skipped.len())
            }
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    proptest::proptest! {
        /// The quick reader of plain rows and the careful one agree: whatever the quick one
        /// reads, the careful one reads to the same bits; what it declines, the careful one
        /// reads or names the problem of.
        #[test]
        fn the_quick_row_reader_agrees_with_the_careful_one(
            values in proptest::collection::vec(proptest::num::f64::ANY, 4),
            style in 0usize..6,
            pad in 0usize..3,
            delimiter in proptest::sample::select(vec![',', ';', '\t', ' ']),
            columns in proptest::sample::select(vec![[0, 1, 2], [1, 2, 3], [3, 0, 1]]),
            junk in proptest::option::of(r#"[a-z"',.+eE0-9 -]{0,6}"#),
        ) {
            let text: Vec<String> = values
                .iter()
                .map(|v| match style {
                    0 => format!("{v}"),
                    1 => format!("{v:.5}"),
                    2 => format!("{v:e}"),
                    3 => format!("{}", (v.clamp(-1e9, 1e9)) as i64),
                    4 => format!("+{:.3}", v.abs()),
                    _ => format!("\"{v:.2}\""),
                })
                .map(|f| format!("{}{f}{}", " ".repeat(pad), " ".repeat(pad)))
                .collect();
            let mut line = text.join(&delimiter.to_string());
            if let Some(j) = junk {
                line.insert_str(line.len() / 2, &j);
            }
            let delim = if delimiter == ' ' || delimiter == '\t' { Delimiter::Whitespace } else { Delimiter::Char(delimiter) };
            let row = RowParser { delimiter: delim, columns };
            let line = line.trim().as_bytes();
            if let Some(v) = line.is_ascii().then(|| row.plain(line)).flatten() {
                let careful = row.careful(line);
                proptest::prop_assert!(careful.is_ok(), "{:?}: careful says {careful:?}", String::from_utf8_lossy(line));
                let c = careful.unwrap();
                proptest::prop_assert!(v.iter().zip(&c).all(|(a, b)| a.to_bits() == b.to_bits()), "{v:?} vs {c:?}");
            }
        }
    }

    proptest::proptest! {
        /// The plain-decimal reader gives the standard library's number, to the bit, for
        /// what it reads, and reads the common forms (at most 15 digits, no exponent).
        #[test]
        fn the_decimal_reader_agrees_with_the_standard_parser(
            sign in proptest::sample::select(vec!["", "-", "+"]),
            int in "[0-9]{0,20}",
            frac in proptest::option::of("[0-9]{0,17}"),
            tail in proptest::sample::select(vec![
                "", ",", " ", "e5", "x", "\n", ",-101.83799,23.1\n", "        ", "/.5.5.5.5", ":;/@`~",
                "E-3,12345678", "\u{7f}\u{80}\u{ff}00000000",
            ]),
        ) {
            let number = format!("{sign}{int}{}", frac.as_ref().map_or(String::new(), |f| format!(".{f}")));
            let text = format!("{number}{tail}");
            let digits = int.len() + frac.as_ref().map_or(0, String::len);
            match decimal(text.as_bytes()) {
                Some((x, used)) => {
                    proptest::prop_assert_eq!(used, number.len());
                    let expect: f64 = number.parse().expect("a number the standard parser reads");
                    proptest::prop_assert_eq!(x.to_bits(), expect.to_bits(), "{}", text);
                }
                None => proptest::prop_assert!(digits == 0 || digits > 15 || tail.starts_with(['e', 'E']), "{}", text),
            }
        }
    }

    /// The block read line by line, every line through `clean`, `plain` and `careful`: what
    /// reading rows straight from the block must agree with.
    fn parse_block_by_lines(text: &[u8], row: &RowParser, skip: bool) -> Block {
        let mut block = Block { points: Vec::new(), lines: 0, error: None, skipped: Vec::new() };
        let mut start = 0;
        while start < text.len() {
            let end = memchr::memchr(b'\n', &text[start..]).map_or(text.len(), |i| start + i + 1);
            block.lines += 1;
            if !line(&mut block, clean(&text[start..end], false), row, false, skip) {
                return block;
            }
            start = end;
        }
        block
    }

    proptest::proptest! {
        /// Rows read straight from a block give what reading it line by line gives: the same
        /// numbers to the bit, the same line count, the same problems on the same lines.
        #[test]
        fn reading_rows_from_the_block_agrees_with_reading_lines(
            rows in proptest::collection::vec((proptest::num::f64::ANY, 0usize..10, proptest::option::of(r#"[a-z"',.+eE0-9 \t\r-]{0,4}"#)), 1..8),
            delimiter in proptest::sample::select(vec![',', ';']),
            columns in proptest::sample::select(vec![[0, 1, 2], [1, 2, 3], [3, 0, 1]]),
            last_newline in proptest::bool::ANY,
            skip in proptest::bool::ANY,
        ) {
            let d = delimiter.to_string();
            let mut text = String::new();
            for (k, (v, style, junk)) in rows.iter().enumerate() {
                let fields: Vec<String> = (0..4).map(|j| format!("{:.4}", v * (j as f64 + 1.0))).collect();
                let mut line = match style {
                    0 => String::new(),
                    1 => "  \t ".to_string(),
                    2 => fields[..2].join(&d),
                    3 => format!(" {} \r", fields.join(&format!(" {d} "))),
                    4 => format!("{}{d}", fields.join(&d)),
                    5 => fields.iter().map(|f| format!("\"{f}\"")).collect::<Vec<_>>().join(&d),
                    6 => format!("{v:e}{d}{v}{d}{}{d}1", v * 2.0),
                    _ => fields.join(&d),
                };
                if let Some(j) = junk {
                    let at = (k * 7) % (line.len() + 1);
                    if line.is_char_boundary(at) {
                        line.insert_str(at, j);
                    }
                }
                text += &line;
                if k + 1 < rows.len() || last_newline {
                    text.push('\n');
                }
            }
            let row = RowParser { delimiter: Delimiter::Char(delimiter), columns };
            let fast = parse_block(text.as_bytes(), &row, skip);
            let slow = parse_block_by_lines(text.as_bytes(), &row, skip);
            let bits = |b: &Block| b.points.iter().map(|p| p.map(f64::to_bits)).collect::<Vec<_>>();
            proptest::prop_assert_eq!(bits(&fast), bits(&slow), "{:?}", text);
            proptest::prop_assert_eq!(fast.lines, slow.lines);
            proptest::prop_assert_eq!(&fast.error, &slow.error);
            proptest::prop_assert_eq!(&fast.skipped, &slow.skipped);
        }
    }

    fn parse_str(text: &str, cols: Option<&str>) -> Result<Samples, CliError> {
        let cols = cols.map(|c| parse_columns(c).unwrap());
        parse(text.as_bytes(), "t.csv".into(), cols.as_ref())
    }

    #[test]
    fn reads_every_delimiter() {
        for text in ["1,2,3\n4,5,6\n", "1;2;3\n4;5;6\n", "1\t2\t3\n4\t5\t6\n", "1  2 3\n 4 5   6\n"] {
            let s = parse_str(text, None).unwrap();
            assert_eq!(s.points, vec![Vector3::new(1.0, 2.0, 3.0), Vector3::new(4.0, 5.0, 6.0)], "{text:?}");
        }
    }

    #[test]
    fn header_bom_crlf_comments_and_names() {
        let text = "\u{feff}# logged by hand\r\nFs,50\r\nax,ay,az,mx,my,mz\r\n0,0,1,10,20,30 # first\r\n\r\n0,0,1,11,21,31\r\n";
        let s = parse_str(text, None).unwrap();
        assert_eq!(s.points[1], Vector3::new(11.0, 21.0, 31.0));
        assert_eq!(s.columns, ["mx".to_string(), "my".into(), "mz".into()]);
        let s = parse_str(text, Some("ax,AY,3")).unwrap();
        assert_eq!(s.points[0], Vector3::new(0.0, 0.0, 1.0));
    }

    #[test]
    fn default_columns_skip_text_columns() {
        let s = parse_str("1,NoFix,2\n", None).unwrap_err();
        assert!(s.to_string().contains("need three numeric columns"), "{s}");
        let s = parse_str("1,NoFix,2,3\n4,Fix,5,6\n", None).unwrap();
        assert_eq!(s.points[1], Vector3::new(4.0, 5.0, 6.0));
    }

    #[test]
    fn bad_values_name_line_and_column() {
        let e = parse_str("x,y,z\n1,2,3\n1,abc,3\n", None).unwrap_err().to_string();
        assert_eq!(e, "t.csv:3: column 2: 'abc' is not a number");
        let e = parse_str("1,2,3\n1,2,NaN\n", None).unwrap_err().to_string();
        assert_eq!(e, "t.csv:2: column 3: value 'NaN' is not finite");
        let e = parse_str("1,2,3\n1,2,inf\n", None).unwrap_err().to_string();
        assert!(e.starts_with("t.csv:2: column 3: value 'inf' is not finite"), "{e}");
        let e = parse_str("1,2,3\n1,2,1e300\n", None).unwrap_err().to_string();
        assert!(e.starts_with("t.csv:2: column 3: value 1e300 is out of range"), "{e}");
        let e = parse_str("1,2,3\n1,2\n", None).unwrap_err().to_string();
        assert_eq!(e, "t.csv:2: expected at least 3 fields, found 2");
        let e = parse_str("x,y,z\n", None).unwrap_err().to_string();
        assert_eq!(e, "t.csv: header only, no samples");
        let e = parse_str("", None).unwrap_err().to_string();
        assert_eq!(e, "t.csv: empty file, no samples");
        let e = parse_str("x,y,z\n1,2,3\n", Some("x,y,w")).unwrap_err().to_string();
        assert_eq!(e, "t.csv:1: no column named 'w' (header: x, y, z)");
        let e = parse_str("1,2,3\n", Some("1,2,9")).unwrap_err().to_string();
        assert_eq!(e, "t.csv:1: column 9 requested, but rows have 3 fields");
    }

    #[test]
    fn column_specs() {
        assert_eq!(parse_columns("2,3,4").unwrap(), [Column::Index(2), Column::Index(3), Column::Index(4)]);
        assert!(parse_columns("0,1,2").is_err());
        assert!(parse_columns("1,2").is_err());
    }
}

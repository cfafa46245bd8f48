//! What a header's column names say: which columns are a magnetometer's x, y, z, and how
//! much each triplet sounds like one (`mag_x` over `mx` over `x`).

/// Unit suffixes that may follow an axis in a column name (`mx_uT`, `Mag X [mG]`).
const UNITS: [&str; 12] = ["ut", "µt", "μt", "nt", "mt", "t", "g", "gauss", "mg", "counts", "raw", "lsb"];

/// The magnetometer's x, y, z columns of a header, by their names: triplets of one prefix
/// with all three axes, the most magnetic-sounding first, then the first in the header.
pub fn named_columns(h: &[String]) -> Option<[usize; 3]> {
    named_triplets(h).first().map(|(_, c)| *c)
}

/// What a column name says: the axis it holds and how much it sounds like a magnetometer
/// (3: says mag, magnetic, compass or field; 2: a one-letter prefix m, b or h; 1: a bare
/// axis letter). `None` for anything else (accelerometer, gyroscope, calibrated output).
fn named_axis(name: &str) -> Option<(usize, u8, String)> {
    let mut clean = String::new();
    let mut depth = 0;
    for c in name.to_lowercase().chars() {
        match c {
            '(' | '[' | '{' => depth += 1,
            ')' | ']' | '}' => depth -= 1,
            _ if depth == 0 => clean.push(c),
            _ => {}
        }
    }
    let mut tokens: Vec<&str> =
        clean.split(|c: char| !c.is_alphanumeric()).filter(|t| !t.is_empty()).collect();
    while tokens.len() > 1 && UNITS.contains(tokens.last().expect("non-empty")) {
        tokens.pop();
    }
    let last = *tokens.last()?;
    let axis_of = |c: char| "xyz".find(c);
    let (axis, prefix) = if last.len() == 1 {
        (axis_of(last.chars().next()?)?, tokens[..tokens.len() - 1].join("_"))
    } else {
        let c = last.chars().last()?;
        let mut p = tokens[..tokens.len() - 1].join("_");
        if !p.is_empty() {
            p.push('_');
        }
        p.push_str(&last[..last.len() - c.len_utf8()]);
        (axis_of(c)?, p)
    };
    let says = |w: &str| prefix.contains(w);
    let rank = if ["acc", "gyr", "quat", "pos", "vel", "euler", "angle", "cal", "grav", "lin"]
        .iter()
        .any(|w| says(w))
    {
        return None;
    } else if ["mag", "compass", "field"].iter().any(|w| says(w)) {
        3
    } else if ["m", "b", "h"].contains(&prefix.as_str()) {
        2
    } else if prefix.is_empty() {
        1
    } else {
        return None;
    };
    Some((axis, rank, prefix))
}

/// Every triplet of columns named like one magnetometer's x, y, z, with its rank (see
/// [`named_columns`]), the most magnetic-sounding first, then in header order.
pub(crate) fn named_triplets(h: &[String]) -> Vec<(u8, [usize; 3])> {
    let named: Vec<Option<(usize, u8, String)>> = h.iter().map(|c| named_axis(c)).collect();
    let mut out = Vec::new();
    for (i, n) in named.iter().enumerate() {
        let Some((0, rank, prefix)) = n else { continue };
        let pick = |axis: usize| {
            named.iter().position(|m| matches!(m, Some((a, _, p)) if *a == axis && p == prefix))
        };
        if let (Some(y), Some(z)) = (pick(1), pick(2)) {
            out.push((*rank, [i, y, z]));
        }
    }
    out.sort_by_key(|t| std::cmp::Reverse(t.0));
    out
}

//! `report`: a self-contained HTML page of an analysis — the verdict first, the
//! calibration, and plots of the data (SVG, drawn with plotters), needing no network.

pub mod html;
pub mod plot;

use crate::options::Options;
use crate::reading::Input;
use crate::Error as CliError;
use html::{escape, Html};
use magfit::faults::FaultKind;
use magfit::judge::coverage::axis_label;
use magfit::judge::indices::{occupancy, spherical};
use magfit::judge::rules::{self, LEVELS, PAPER_RULES};
use magfit::judge::Verdict;
use magfit::{vector_error, Calibration, Distortion};
use magfit_io::output::{pct, verdict_word, JudgementJson};
use plot::{Mark, Panel, Series};
use plotters::style::RGBColor;
use std::fmt::Write;

/// Samples the plots are drawn from at most (they draw a few thousand of them).
const PLOT_SAMPLES: usize = 20_000;

/// Standard deviation over mean, in one pass (Welford's update).
fn streaming_spread(values: impl Iterator<Item = f64>) -> f64 {
    let (mut n, mut mean, mut m2) = (0.0f64, 0.0f64, 0.0f64);
    for x in values {
        n += 1.0;
        let d = x - mean;
        mean += d / n;
        m2 += d * (x - mean);
    }
    (m2 / n.max(1.0)).sqrt() / mean
}

/// An HTML report and its figures.
#[derive(Debug, Clone)]
pub struct Report {
    /// The page.
    pub html: String,
    /// Each figure as its own SVG document, by name (`--svg DIR` writes `NAME.svg`).
    pub figures: Vec<(String, String)>,
    pub source: String,
    pub verdict: Verdict,
    /// What the one-line summary adds: the path, or why there is no calibration.
    pub remark: String,
}

impl Report {
    /// The line that says what was written where.
    pub fn summary(&self, written: &std::path::Path) -> String {
        format!(
            "{}: {} — wrote {}{}\n",
            self.source,
            verdict_word(self.verdict),
            written.display(),
            self.remark
        )
    }
}

/// The report of `input`, on the path `fit` would take.
pub fn report(input: &Input, args: &Options) -> Result<Report, CliError> {
    let inclination = crate::site::inclination(&args.field_flags)?;
    let mut samples = crate::reading::read_input(input)?;
    if args.vehicle {
        return vehicle(input, args, "--vehicle");
    }
    // Read before the readings are handed over, once: it chooses the level-turn path, and
    // else gives the heading section.
    let acc = crate::accel::accelerometer(&samples, &input.source, &args.accel, Some(&args.gyro))?;
    // A vehicle's level turns, chosen by themselves as `fit` chooses them.
    if let Some(why) = crate::vehicle::chosen(acc.as_ref(), &samples, false, &input.source) {
        return vehicle(input, args, why);
    }
    crate::vehicle::no_deviation_here(args.heading_column.as_deref())?;
    let options = magfit::Options { inlier_flags: true, ..args.judge.pipeline(args.known, args.window) };
    // The plots draw every sample, so the pipeline gets a copy.
    let calibrated =
        crate::reading::calibrate_keeping(&mut samples, &input.source, &args.gyro, &options, true)?;
    let points = &samples.points;
    // Data that cannot be fitted are the data a user most needs to look at.
    let fitted = match calibrated.fit() {
        Ok(f) => f.clone(),
        Err(e) => return Ok(unfittable(&samples, e, &calibrated.judgement)),
    };
    let kept = calibrated.inliers.clone().unwrap_or_else(|| vec![true; points.len()]);
    let (overall, windows) = (calibrated.judgement, calibrated.windows);
    let cal = fitted.calibration;

    let mut html = Html::new(&format!("magfit report: {}", samples.source));
    let mut svgs: Vec<(&str, String)> = Vec::new();
    let j = JudgementJson::new(&overall);

    // Verdict first: what a person came for.
    let mut v = verdict_block(overall.verdict, &j.reasons, points.len(), &samples.source);
    if !j.missing_directions.is_empty() {
        v.push_str("<p>Missing directions (sensor frame):</p><ul id=\"missing\">");
        for m in &j.missing_directions {
            let d = m.direction;
            let _ = write!(v, "<li>({:+.2}, {:+.2}, {:+.2}): {}</li>", d[0], d[1], d[2], escape(&m.advice));
        }
        v.push_str("</ul>");
    }
    html.raw(&v);

    // The calibration, and the residual before and after.
    html.section("calibration", "Calibration");
    html.text(&format!(
        "calibrated = matrix · (raw − offset), in the input's units (columns {}). Model {}, {}.",
        samples.columns.join(", "),
        fitted.model.name(),
        if fitted.refined { "geometrically refined" } else { "closed form" }
    ));
    let m = cal.matrix;
    html.table(
        "calibration",
        &["", "x", "y", "z"],
        &[
            vec![
                "offset".into(),
                magfit_io::output::sig(cal.offset.x),
                magfit_io::output::sig(cal.offset.y),
                magfit_io::output::sig(cal.offset.z),
            ],
            vec![
                "matrix row 1".into(),
                magfit_io::output::sig(m[(0, 0)]),
                magfit_io::output::sig(m[(0, 1)]),
                magfit_io::output::sig(m[(0, 2)]),
            ],
            vec![
                "matrix row 2".into(),
                magfit_io::output::sig(m[(1, 0)]),
                magfit_io::output::sig(m[(1, 1)]),
                magfit_io::output::sig(m[(1, 2)]),
            ],
            vec![
                "matrix row 3".into(),
                magfit_io::output::sig(m[(2, 0)]),
                magfit_io::output::sig(m[(2, 1)]),
                magfit_io::output::sig(m[(2, 2)]),
            ],
        ],
    );
    // The plots draw a few thousand points: an even selection of the samples is all they
    // need, and memory stays bounded on a file of millions (the statistics use every one).
    let stride = points.len().div_ceil(PLOT_SAMPLES).max(1);
    let shown: Vec<usize> = (0..points.len()).step_by(stride).collect();
    let raw_spread = streaming_spread(points.iter().map(|h| h.norm()));
    let raw_mag: Vec<f64> = shown.iter().map(|&i| points[i].norm()).collect();
    let cal_mag: Vec<f64> = shown.iter().map(|&i| cal.apply(&points[i]).norm()).collect();
    html.table(
        "residual",
        &["", "value"],
        &[
            vec!["field (mean |calibrated|)".into(), magfit_io::output::sig(cal.field)],
            vec!["spread of |B| before (std / mean of |raw|)".into(), pct(raw_spread)],
            vec!["residual after (RMS of |calibrated| / field − 1)".into(), pct(fitted.residual_rms)],
            vec![
                "predicted full-sphere error".into(),
                j.predicted_error.map_or("undetermined".into(), |p| {
                    let heading =
                        if p < 1.0 { magfit_io::output::heading_text(p, inclination) } else { String::new() };
                    pct(p) + &heading
                }),
            ],
            vec!["the paper's fuzzy prediction".into(), pct(j.fuzzy_error)],
            vec![
                "units".into(),
                crate::units::field_note(
                    cal.field,
                    crate::units::units_of(args.field_flags.units, &samples).0,
                    samples.whole_numbers,
                )
                .1,
            ],
        ],
    );
    for w in &fitted.warnings {
        html.text(&format!("Warning: {w}"));
    }
    // With an accelerometer: the still samples, the alignment, the dip, the heading error.
    if let Some(acc) = &acc {
        let h = crate::accel::analyse(points, acc, &cal, inclination, j.predicted_error);
        let wmm = crate::site::site(&args.field_flags.site)?;
        let rows: Vec<Vec<String>> = crate::accel::lines(&h, wmm.as_ref(), points.len())
            .lines()
            .map(|l| {
                let (label, rest) = l.split_at(l.char_indices().nth(10).map_or(l.len(), |(i, _)| i));
                vec![label.trim().to_string(), rest.trim().to_string()]
            })
            .collect();
        html.table("heading", &["accelerometer", "(docs/heading.md)"], &rows);
    }

    // Projections with outlines.
    html.section("projections", "Raw and calibrated samples");
    let planes = [(0, 1, "xy"), (1, 2, "yz"), (0, 2, "xz")];
    let sphere = Calibration::identity(cal.field);
    // The fitted samples of the selection, and every sample left out (they are few, and
    // what the reader looks for).
    let fitted_shown: Vec<usize> = shown.iter().copied().filter(|&i| kept[i]).collect();
    let left_out: Vec<usize> = (0..points.len()).filter(|&i| !kept[i]).collect();
    let raw_of = |idx: &[usize], i: usize, k: usize| -> Vec<(f64, f64)> {
        idx.iter().map(|&n| (points[n][i], points[n][k])).collect()
    };
    let cal_of = |idx: &[usize], i: usize, k: usize| -> Vec<(f64, f64)> {
        idx.iter()
            .map(|&n| {
                let c = cal.apply(&points[n]);
                (c[i], c[k])
            })
            .collect()
    };
    let mut panels = Vec::new();
    for (i, k, name) in planes {
        panels.push(Panel {
            title: format!("raw, {name} ({}, {})", samples.columns[i], samples.columns[k]),
            points: raw_of(&fitted_shown, i, k),
            rejected: raw_of(&left_out, i, k),
            outline: cal.outline(i, k, 200),
            colour: RGBColor(200, 40, 40),
            axes: [raw_axis(&samples.columns[i]), raw_axis(&samples.columns[k])],
        });
    }
    for (i, k, name) in planes {
        panels.push(Panel {
            title: format!("calibrated, {name}"),
            points: cal_of(&fitted_shown, i, k),
            rejected: cal_of(&left_out, i, k),
            outline: sphere.outline(i, k, 200),
            colour: RGBColor(30, 90, 200),
            axes: [AXES[i], AXES[k]].map(|a| format!("calibrated {a} (input units)")),
        });
    }
    let svg = plot::projections(&panels, 3);
    html.figure("fig-projections", &svg, "Top: raw samples with the outline of the fitted ellipsoid. Bottom: calibrated samples with the circle of radius `field`. Orange: samples left out of the fit.");
    svgs.push(("projections", svg));

    // What was left out, and |B| along the recording with the disturbed stretches shaded.
    html.section("outliers", "Samples left out");
    match &overall.outliers {
        Some(o) => {
            let rows: Vec<Vec<String>> = o
                .faults
                .iter()
                .map(|f| vec![f.kind.name().to_string(), f.count.to_string(), f.to_string()])
                .collect();
            html.text(&format!(
                "{} of {} samples ({:.1} %) left out of the fit.",
                o.dropped,
                o.samples,
                o.fraction() * 100.0
            ));
            if !rows.is_empty() {
                html.table("outliers", &["kind", "samples", "what and where"], &rows);
            }
        }
        None => {
            html.text("Every sample was fitted (--keep-outliers).");
        }
    }
    let stretches: Vec<(usize, usize)> = overall
        .outliers
        .iter()
        .flat_map(|o| &o.faults)
        .filter(|f| matches!(f.kind, FaultKind::Disturbance | FaultKind::CalibrationChange))
        .flat_map(|f| f.ranges.iter().copied())
        .collect();
    let mut along: Vec<(usize, f64, bool)> =
        shown.iter().map(|&i| (i, cal.apply(&points[i]).norm() / cal.field, kept[i])).collect();
    along.extend(
        left_out
            .iter()
            .filter(|&&i| i % stride != 0)
            .map(|&i| (i, cal.apply(&points[i]).norm() / cal.field, false)),
    );
    along.sort_unstable_by_key(|p| p.0);
    let svg = plot::magnitude_series(&along, points.len(), &stretches);
    html.figure("fig-series", &svg, "A calibrated sensor reads the same |B| in every orientation. Shaded: disturbed stretches and changes of calibration; orange: samples left out.");
    svgs.push(("series", svg));

    // Coverage: the paper's Fig. 1 and the equal-area share.
    html.section("coverage", "Coverage of the sphere");
    let occupied = occupancy(points, &cal.offset);
    let angles: Vec<(f64, f64)> = shown.iter().map(|&i| spherical(&(points[i] - cal.offset))).collect();
    let marks: Vec<Mark> = overall
        .missing_directions
        .iter()
        .map(|m| {
            let (phi, theta) = spherical(&m.direction);
            Mark { phi, theta, label: axis_label(&m.direction) }
        })
        .collect();
    let svg = plot::coverage_map(&occupied, &angles, &marks);
    html.figure(
        "fig-coverage",
        &svg,
        &format!(
            "X = {} of 648 bins empty. Equal-area coverage: {:.0} % of 100 cells hold a calibrated direction. Red crosses: centres of the largest empty regions.",
            j.indices.x_empty_bins,
            j.coverage * 100.0
        ),
    );
    svgs.push(("coverage", svg));

    // |B| before and after.
    html.section("histogram", "Field magnitude before and after");
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (mr, mc) = (mean(&raw_mag), mean(&cal_mag));
    let svg = plot::magnitude_histogram(
        &raw_mag.iter().map(|x| x / mr).collect::<Vec<_>>(),
        &cal_mag.iter().map(|x| x / mc).collect::<Vec<_>>(),
    );
    html.figure("fig-histogram", &svg, "A calibrated sensor reads the same |B| in every orientation: the blue histogram should be one narrow peak at 1.");
    svgs.push(("histogram", svg));

    // Windows.
    if !windows.is_empty() {
        html.section("windows", "Windows");
        let reference = Distortion::undone_by(&cal);
        let against: Vec<Option<f64>> = windows
            .iter()
            .map(|w| w.fit.as_ref().ok().map(|f| vector_error(&f.calibration, &reference)))
            .collect();
        let rows: Vec<Vec<String>> = windows
            .iter()
            .zip(&against)
            .map(|(w, a)| {
                vec![
                    format!("{}–{}", w.start, w.end),
                    format!("{:.3}", w.indices.x_norm),
                    format!("{:.3}", w.indices.y_norm),
                    format!("{:.3}", w.indices.z_norm),
                    pct(w.fuzzy_error),
                    w.predicted_error.map_or("undetermined".into(), pct),
                    a.map_or("no fit".into(), pct),
                    format!("{:.0} %", w.coverage * 100.0),
                    verdict_word(w.verdict).into(),
                ]
            })
            .collect();
        html.table(
            "windows",
            &["samples", "X", "Y", "Z", "fuzzy", "predicted", "vs whole file", "coverage", "verdict"],
            &rows,
        );
        let labels: Vec<String> = windows
            .iter()
            .map(|w| if w.verdict == Verdict::Accept { "A".into() } else { "R".into() })
            .collect();
        let svg = plot::per_group(
            "Per window: predicted error and the error against the whole file's calibration",
            &[
                Series { name: "vs whole file", values: against.clone(), colour: RGBColor(0, 0, 0) },
                Series {
                    name: "fuzzy (paper)",
                    values: windows.iter().map(|w| Some(w.fuzzy_error)).collect(),
                    colour: RGBColor(200, 40, 40),
                },
                Series {
                    name: "information-based",
                    values: windows.iter().map(|w| w.predicted_error).collect(),
                    colour: RGBColor(30, 90, 200),
                },
            ],
            &labels,
            &[("max error", options.judge.max_error)],
        );
        html.figure("fig-windows", &svg, "As the paper's Fig. 5. With real data the true error is unknown; each window's calibration is compared with the whole file's instead. Labels: A accept, R reject.");
        svgs.push(("windows", svg));
    }

    // The fuzzy system: inputs, memberships, and which rules fired.
    html.section("fuzzy", "The paper's fuzzy system");
    let system = rules::paper_system();
    let inputs = [
        ("X (empty bins)", j.indices.x_norm),
        ("Y (axis span)", j.indices.y_norm),
        ("Z (hull volume)", j.indices.z_norm),
    ];
    let rows: Vec<Vec<String>> = inputs
        .iter()
        .zip(&system.inputs)
        .map(|((name, x), sets)| {
            let mut row = vec![name.to_string(), format!("{x:.3}")];
            row.extend(sets.iter().map(|s| format!("{:.3}", s.degree(*x))));
            row
        })
        .collect();
    html.table("fuzzy-inputs", &["input", "normalised", "μ S", "μ M", "μ L"], &rows);
    let labels: Vec<String> = system
        .rules
        .iter()
        .map(|r| {
            let l: String = r.antecedent.iter().map(|s| s.map_or("*", |k| LEVELS[k])).collect();
            format!("{l}→{}", LEVELS[r.consequent])
        })
        .collect();
    let svg = plot::rule_firing(&labels, &overall.rule_firing);
    html.figure(
        "fig-rules",
        &svg,
        &format!("Output: fuzzy error {} (a prediction of the full-sphere error ε).", pct(j.fuzzy_error)),
    );
    svgs.push(("rules", svg));
    let mut fired: Vec<(usize, f64)> =
        overall.rule_firing.iter().copied().enumerate().filter(|(_, w)| *w > 1e-3).collect();
    fired.sort_by(|a, b| b.1.total_cmp(&a.1));
    let rows: Vec<Vec<String>> = fired
        .iter()
        .map(|&(k, w)| {
            let levels = [k / 9, (k / 3) % 3, k % 3];
            let paper = PAPER_RULES
                .iter()
                .position(|(l, _)| *l == levels)
                .map_or(String::new(), |p| format!("rule {}", p + 1));
            vec![labels[k].clone(), format!("{w:.3}"), paper]
        })
        .collect();
    html.table("fuzzy-rules", &["rule (X Y Z → error)", "firing strength", "in the paper"], &rows);
    html.text("Rules: S small, M middle, L large. The paper gives nine of the 27; the rest follow its monotone logic (see README).");

    Ok(Report {
        html: html.finish(),
        figures: svgs.into_iter().map(|(n, s)| (n.to_string(), s)).collect(),
        source: samples.source.clone(),
        verdict: overall.verdict,
        remark: String::new(),
    })
}

/// The report of a vehicle's level turns: the verdict in turns, the calibration, what the
/// turns determine and what is assumed, the ellipse in the plane of turning (raw, with the
/// fitted ellipse; calibrated, with its circle) and, with `--heading-column`, the
/// deviation curve through the pairs.
fn vehicle(input: &Input, args: &Options, why: &'static str) -> Result<Report, CliError> {
    use magfit::nalgebra::{Matrix3, Vector3};
    let (report, _) = crate::vehicle::calibrate(&crate::vehicle::VehicleArgs::of(args, input, why))?;
    let samples = crate::reading::read_input(input)?;
    let acc = crate::accel::accelerometer(&samples, &input.source, &args.accel, Some(&args.gyro))?;
    let downs = acc.as_ref().map(crate::vehicle::downs_of);
    let p = &report.planar;
    let cal = Calibration {
        offset: Vector3::from(report.offset),
        matrix: Matrix3::from_fn(|i, j| report.matrix[i][j]),
        field: report.field,
    };
    let alignment = Matrix3::from_fn(|i, j| p.alignment.matrix[i][j]);
    let down = Vector3::from(p.down).normalize();
    // A basis of the plane of turning, in the accelerometer's axes.
    let seed = if down.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let a = (seed - down * seed.dot(&down)).normalize();
    let b = down.cross(&a);
    let calibrated: Vec<Vector3<f64>> = samples.points.iter().map(|m| alignment * cal.apply(m)).collect();
    let horizontal = |c: &Vector3<f64>| c - down * c.dot(&down);
    let n = calibrated.len().max(1) as f64;
    let h_mean = calibrated.iter().map(|c| horizontal(c).norm()).sum::<f64>() / n;
    let v_mean = calibrated.iter().map(|c| c.dot(&down)).sum::<f64>() / n;
    // The raw readings in the plane the same basis turns into the magnetometer's axes.
    let inverse = cal.matrix.try_inverse().unwrap_or_else(Matrix3::identity);
    let (ra, rb) = (alignment.transpose() * a, alignment.transpose() * b);
    let ellipse: Vec<(f64, f64)> = (0..=72)
        .map(|k| {
            let t = (k * 5) as f64;
            let c = (a * t.to_radians().cos() + b * t.to_radians().sin()) * h_mean + down * v_mean;
            let raw = cal.offset + inverse * (alignment.transpose() * c);
            (raw.dot(&ra), raw.dot(&rb))
        })
        .collect();
    let circle: Vec<(f64, f64)> = (0..=72)
        .map(|k| ((k * 5) as f64).to_radians())
        .map(|t| (h_mean * t.cos(), h_mean * t.sin()))
        .collect();
    let panels = vec![
        Panel {
            title: "raw, in the plane of turning".into(),
            points: samples.points.iter().map(|m| (m.dot(&ra), m.dot(&rb))).collect(),
            rejected: Vec::new(),
            outline: ellipse,
            colour: RGBColor(200, 40, 40),
            axes: ["raw, along the plane's first axis".into(), "raw, along its second".into()],
        },
        Panel {
            title: "calibrated, horizontal".into(),
            points: calibrated.iter().map(|c| (horizontal(c).dot(&a), horizontal(c).dot(&b))).collect(),
            rejected: Vec::new(),
            outline: circle,
            colour: RGBColor(30, 90, 200),
            axes: ["calibrated, input units".into(), "calibrated, input units".into()],
        },
    ];
    let mut svgs: Vec<(&str, String)> = Vec::new();
    let mut html = Html::new(&format!("magfit report: {}", samples.source));
    html.raw(&verdict_block(report.verdict, &report.reasons, report.samples, &samples.source));
    html.section("calibration", "Level-turn calibration");
    html.text(&format!(
        "calibrated = matrix · (raw − offset), in the input's units (columns {}); the level-turn path ({}), docs/vehicle.md.",
        samples.columns.join(", "),
        match why {
            "--vehicle" => "--vehicle",
            "level accelerometer" => "the accelerometer stayed level",
            _ => "the samples lie on one plane",
        }
    ));
    let sig = magfit_io::output::sig;
    let mut rows =
        vec![vec!["offset".into(), sig(report.offset[0]), sig(report.offset[1]), sig(report.offset[2])]];
    for (k, r) in report.matrix.iter().enumerate() {
        rows.push(vec![format!("matrix row {}", k + 1), sig(r[0]), sig(r[1]), sig(r[2])]);
    }
    html.table("calibration", &["", "x", "y", "z"], &rows);
    html.table(
        "planar",
        &["", "level turns"],
        &[
            vec!["field".into(), sig(report.field)],
            vec!["estimated".into(), p.estimated.join(", ")],
            vec!["assumed".into(), p.assumed.join("; ")],
            vec![
                "turned".into(),
                format!("{:.0}° clockwise, {:.0}° anticlockwise", p.turned_deg[0], p.turned_deg[1]),
            ],
            vec!["largest gap in heading".into(), format!("{:.0}°", p.largest_gap_deg)],
            vec!["residual".into(), format!("{} of the horizontal field", pct(p.residual_rms))],
            vec![
                "heading".into(),
                format!(
                    "{:.2}° RMS predicted over level turns, every heading",
                    report.predicted_heading_error_deg
                ),
            ],
        ],
    );
    html.section("ellipse", "The plane of turning");
    let svg = plot::projections(&panels, 2);
    html.figure(
        "fig-ellipse",
        &svg,
        "Left: the raw readings in the plane of turning and the ellipse fitted to them. Right: calibrated, their horizontal part on the circle of the mean horizontal field.",
    );
    svgs.push(("ellipse", svg));
    if let Some(d) = &report.deviation {
        let column = magfit_io::input::Column::Name(d.column.clone());
        let reference = magfit_io::input::read_columns(&samples, &input.source, &[column])?.remove(0);
        let pairs: Vec<(f64, f64)> = calibrated
            .iter()
            .enumerate()
            .filter_map(|(i, c)| {
                let down = downs.as_ref().and_then(|d| d[i]).unwrap_or(down);
                let psi = magfit::heading::heading(&down, c, &Vector3::x())?;
                Some((psi, magfit::heading::wrap_deg(reference[i]? - psi)))
            })
            .collect();
        let curve_at = |psi: f64| {
            let [ca, cb, cc, cd, ce] = d.coefficients_deg;
            let r = psi.to_radians();
            ca + cb * r.sin() + cc * r.cos() + cd * (2.0 * r).sin() + ce * (2.0 * r).cos()
        };
        let curve: Vec<(f64, f64)> = (0..=360).map(|k| (k as f64, curve_at(k as f64))).collect();
        html.section("deviation", "Deviation curve");
        html.text(&format!(
            "Against {}: {:.2}° RMS after the curve δ(ψ) = A + B sin ψ + C cos ψ + D sin 2ψ + E cos 2ψ (before {:.2}°, {} pairs).",
            d.column, d.residual_rms_deg, d.before_rms_deg, d.pairs
        ));
        let svg = plot::deviation_curve(&pairs, &curve);
        html.figure("fig-deviation", &svg, "The reference's heading less the compass's at each pair, and the fitted curve: apply adds it to heading_deg.");
        svgs.push(("deviation", svg));
        let card: Vec<Vec<String>> =
            d.card.iter().map(|[h, v]| vec![format!("{h:03.0}°"), format!("{v:+.2}°")]).collect();
        html.table("card", &["compass heading", "deviation"], &card);
    }
    Ok(Report {
        html: html.finish(),
        figures: svgs.into_iter().map(|(n, s)| (n.to_string(), s)).collect(),
        source: samples.source.clone(),
        verdict: report.verdict,
        remark: " (level turns)".into(),
    })
}

/// The report of data no calibration can be fitted to: the verdict and why, and the raw
/// samples as they are, so that the user sees what went wrong.
fn unfittable(
    samples: &magfit_io::input::Samples,
    error: &magfit::Error,
    overall: &magfit::judge::Judgement,
) -> Report {
    let points = &samples.points;
    let j = JudgementJson::new(overall);
    let mut html = Html::new(&format!("magfit report: {}", samples.source));
    html.raw(&verdict_block(overall.verdict, &j.reasons, points.len(), &samples.source));
    html.section("calibration", "No calibration");
    html.text(&format!(
        "No calibration is shown because none can be fitted to these samples: {error}. They were read from the columns {} ({}).",
        samples.columns.join(", "),
        samples.column_note
    ));
    html.section("projections", "Raw samples");
    let panels: Vec<Panel> = [(0, 1, "xy"), (1, 2, "yz"), (0, 2, "xz")]
        .into_iter()
        .map(|(i, k, name)| Panel {
            title: format!("raw, {name}"),
            points: points.iter().map(|h| (h[i], h[k])).collect(),
            rejected: Vec::new(),
            outline: Vec::new(),
            colour: RGBColor(200, 40, 40),
            axes: [raw_axis(&samples.columns[i]), raw_axis(&samples.columns[k])],
        })
        .collect();
    let svg = plot::projections(&panels, 3);
    html.figure("fig-projections", &svg, "The raw samples in the three projections: a turn about one axis shows as a line or a circle in one of them.");
    Report {
        html: html.finish(),
        figures: vec![("projections".to_string(), svg)],
        source: samples.source.clone(),
        verdict: overall.verdict,
        remark: format!(" (no calibration: {error})"),
    }
}

/// The verdict and its reasons, first in every report: what a person came for.
fn verdict_block(verdict: Verdict, reasons: &[String], samples: usize, source: &str) -> String {
    let class = if verdict == Verdict::Accept { "accept" } else { "reject" };
    let mut v = format!(
        "<div id=\"verdict\" class=\"verdict {class}\">{} — {samples} samples of {}</div>\n<ul id=\"reasons\">",
        verdict_word(verdict),
        escape(source)
    );
    for r in reasons {
        let _ = write!(v, "<li>{}</li>", escape(r));
    }
    v.push_str("</ul>");
    v
}

/// The sensor axes, in column order.
const AXES: [&str; 3] = ["x", "y", "z"];

/// A raw column's axis title: its name, with the input's units.
fn raw_axis(column: &str) -> String {
    format!("{column} (raw, input units)")
}

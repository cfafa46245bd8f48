//! SVG figures, drawn with plotters. Presentation only: every number comes from the core.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One series of a per-group figure.
pub struct Series<'a> {
    pub name: &'a str,
    pub values: Vec<Option<f64>>,
    pub colour: RGBColor,
}

/// The paper's Fig. 5: errors per group on a log scale, with each group's label written
/// above it and the limits drawn as dashed lines.
pub fn per_group(title: &str, series: &[Series<'_>], labels: &[String], limits: &[(&str, f64)]) -> String {
    let n = labels.len();
    let finite =
        series.iter().flat_map(|s| s.values.iter().flatten()).copied().filter(|v| *v > 0.0 && v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let (lo, hi) = if lo.is_finite() { (lo.min(1e-3) / 20.0, hi.max(0.2) * 2.0) } else { (1e-4, 1.0) };
    // Room above the data for the legend (log scale), so that it covers none of them.
    let f = legend_share(limits.len() + series.len(), 378.0);
    let hi = f64::exp((hi.ln() - f * lo.ln()) / (1.0 - f));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (820, 480)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(16)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.5f64..(n as f64 + 0.5), (lo..hi).log_scale())
        else {
            return svg_fallback(title);
        };
        let _ = chart
            .configure_mesh()
            .x_desc("group")
            .y_desc("full-sphere vector error ε")
            .x_labels(n.min(20))
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{:.2} %", y * 100.0))
            .draw();
        for (name, value) in limits {
            let style = ShapeStyle::from(&BLACK.mix(0.5)).stroke_width(1);
            let _ = chart
                .draw_series(DashedLineSeries::new([(0.5, *value), (n as f64 + 0.5, *value)], 6, 4, style))
                .map(|s| {
                    s.label(format!("{name} ({:.1} %)", value * 100.0))
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.5)))
                });
        }
        for s in series {
            let points: Vec<(f64, f64)> = s
                .values
                .iter()
                .enumerate()
                .filter_map(|(i, v)| {
                    v.filter(|v| *v > 0.0 && v.is_finite()).map(|v| ((i + 1) as f64, v.max(lo)))
                })
                .collect();
            let colour = s.colour;
            let _ = chart.draw_series(LineSeries::new(points.clone(), colour.stroke_width(2))).map(|l| {
                l.label(s.name).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour))
            });
            let _ = chart.draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())));
        }
        // Each group's label under it, in the empty band below the data.
        let under = lo * 1.6;
        let centred =
            ("sans-serif", 12).into_font().into_text_style(&root).pos(Pos::new(HPos::Center, VPos::Center));
        let _ = chart.draw_series(
            labels
                .iter()
                .enumerate()
                .map(|(i, l)| Text::new(l.clone(), ((i + 1) as f64, under), centred.clone())),
        );
        legend(&mut chart);
        let _ = root.present();
    }
    svg
}

/// The legend in the upper right, in the room [`legend_share`] kept free of data.
fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
) {
    let _ = chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.9))
        .draw();
}

/// The share of a plot's height its legend of `entries` needs at the top (16 px a line,
/// a border and a gap), for a plotting area `height` pixels high.
fn legend_share(entries: usize, height: f64) -> f64 {
    ((16.0 * entries as f64 + 24.0) / height).min(0.5)
}

fn svg_fallback(title: &str) -> String {
    format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"820\" height=\"60\"><text x=\"10\" y=\"30\">{title}: no data</text></svg>")
}

/// At most this many points per scatter plot: enough to see the shape, small enough that
/// a report of a million samples stays a few megabytes.
const MAX_POINTS: usize = 3000;

fn thin<T: Copy>(v: &[T]) -> impl Iterator<Item = T> + '_ {
    v.iter().step_by(v.len().div_ceil(MAX_POINTS).max(1)).copied()
}

/// One projection panel: points and an outline.
pub struct Panel {
    pub title: String,
    pub points: Vec<(f64, f64)>,
    /// Samples the robust fit left out, drawn in [`REJECTED`] over the rest.
    pub rejected: Vec<(f64, f64)>,
    pub outline: Vec<(f64, f64)>,
    pub colour: RGBColor,
    /// The horizontal and vertical axes' names, with their units.
    pub axes: [String; 2],
}

/// The colour of samples left out of the fit, in every plot.
pub const REJECTED: RGBColor = RGBColor(235, 140, 0);

/// Raw and calibrated points in the three projections, each with its fitted outline:
/// a grid of `columns` panels per row, equal scales on both axes.
pub fn projections(panels: &[Panel], columns: usize) -> String {
    let rows = panels.len().div_ceil(columns);
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (330 * columns as u32, 330 * rows as u32)).into_drawing_area();
        let _ = root.fill(&WHITE);
        for (area, panel) in root.split_evenly((rows, columns)).iter().zip(panels) {
            let all = panel.points.iter().chain(&panel.outline).chain(&panel.rejected);
            let (mut lo, mut hi) = ((f64::INFINITY, f64::INFINITY), (f64::NEG_INFINITY, f64::NEG_INFINITY));
            for &(x, y) in all {
                lo = (lo.0.min(x), lo.1.min(y));
                hi = (hi.0.max(x), hi.1.max(y));
            }
            if !lo.0.is_finite() {
                continue;
            }
            // Equal scales: a circle must look like one.
            let half = 0.55 * (hi.0 - lo.0).max(hi.1 - lo.1).max(f64::MIN_POSITIVE);
            let (cx, cy) = (0.5 * (lo.0 + hi.0), 0.5 * (lo.1 + hi.1));
            let Ok(mut chart) = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 14))
                .margin(8)
                .x_label_area_size(38)
                .y_label_area_size(58)
                .build_cartesian_2d((cx - half)..(cx + half), (cy - half)..(cy + half))
            else {
                continue;
            };
            let _ = chart
                .configure_mesh()
                .x_labels(5)
                .y_labels(5)
                .x_desc(&panel.axes[0])
                .y_desc(&panel.axes[1])
                .axis_desc_style(("sans-serif", 11))
                .light_line_style(WHITE)
                .draw();
            let colour = panel.colour;
            let _ =
                chart.draw_series(thin(&panel.points).map(|p| Circle::new(p, 1, colour.mix(0.5).filled())));
            let _ = chart.draw_series(thin(&panel.rejected).map(|p| Circle::new(p, 2, REJECTED.filled())));
            let mut outline = panel.outline.clone();
            if let Some(&first) = outline.first() {
                outline.push(first);
            }
            let _ = chart.draw_series(LineSeries::new(outline, BLACK.stroke_width(2)));
        }
        let _ = root.present();
    }
    svg
}

/// A missing region to mark on the coverage map.
pub struct Mark {
    pub phi: f64,
    pub theta: f64,
    pub label: String,
}

/// The paper's Fig. 1: the φ–θ plane cut into 10° × 10° bins, empty bins shaded, samples
/// as dots, the centres of the largest empty regions marked.
pub fn coverage_map(occupied: &[bool], points: &[(f64, f64)], marks: &[Mark]) -> String {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (820, 440)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption("Sample directions in the φ–θ plane (grey: empty 10° bins)", ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(48)
            .build_cartesian_2d(-180f64..180f64, -90f64..90f64)
        else {
            return svg_fallback("coverage");
        };
        let _ = chart.configure_mesh().x_desc("φ (°)").y_desc("θ (°)").x_labels(13).y_labels(7).draw();
        let _ = chart.draw_series(occupied.iter().enumerate().filter(|(_, o)| !**o).map(|(k, _)| {
            let (i, j) = ((k % 36) as f64, (k / 36) as f64);
            let x0 = -180.0 + 10.0 * i;
            let y0 = -90.0 + 10.0 * j;
            Rectangle::new([(x0, y0), (x0 + 10.0, y0 + 10.0)], RGBColor(200, 200, 200).filled())
        }));
        let _ = chart.draw_series(thin(points).map(|p| Circle::new(p, 1, RGBColor(30, 90, 200).filled())));
        for m in marks {
            let _ = chart.draw_series(std::iter::once(Cross::new((m.phi, m.theta), 8, RED.stroke_width(3))));
            let _ = chart.draw_series(std::iter::once(Text::new(
                m.label.clone(),
                ((m.phi + 4.0).min(150.0), (m.theta + 4.0).min(82.0)),
                ("sans-serif", 14).into_font().color(&RED),
            )));
        }
        let _ = root.present();
    }
    svg
}

/// Histograms of |B| / mean |B| before and after calibration.
pub fn magnitude_histogram(before: &[f64], after: &[f64]) -> String {
    const BINS: usize = 60;
    // The range the data take (1st to 99th percentile of both, padded), not a fixed one:
    // a calibrated sensor within ±3 % would otherwise fill two bins.
    let mut all: Vec<f64> = before.iter().chain(after).copied().filter(|x| x.is_finite()).collect();
    all.sort_by(f64::total_cmp);
    let pick = |q: f64| all.get(((all.len().saturating_sub(1)) as f64 * q) as usize).copied().unwrap_or(1.0);
    let (p1, p99) = (pick(0.01), pick(0.99));
    let pad = 0.1 * (p99 - p1).max(1e-3);
    let (lo, hi) = (p1 - pad, p99 + pad);
    let count = |v: &[f64]| {
        let mut c = vec![0usize; BINS];
        for &x in v {
            let k = ((x - lo) / (hi - lo) * BINS as f64).floor();
            if (0.0..BINS as f64).contains(&k) {
                c[k as usize] += 1;
            }
        }
        c
    };
    let (cb, ca) = (count(before), count(after));
    // Room above the highest bar for the legend.
    let top = cb.iter().chain(&ca).copied().max().unwrap_or(1).max(1) as f64 / (1.0 - legend_share(2, 270.0));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (820, 360)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption("|B| relative to its mean, before and after calibration", ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(lo..hi, 0f64..top)
        else {
            return svg_fallback("histogram");
        };
        let _ = chart
            .configure_mesh()
            .x_desc("|B| / mean |B|")
            .y_desc("samples")
            .y_label_formatter(&|y| format!("{y:.0}"))
            .draw();
        let width = (hi - lo) / BINS as f64;
        for (counts, colour, name) in
            [(&cb, RGBColor(200, 40, 40), "before (raw)"), (&ca, RGBColor(30, 90, 200), "after")]
        {
            let _ = chart
                .draw_series(counts.iter().enumerate().map(|(k, &c)| {
                    let x0 = lo + k as f64 * width;
                    Rectangle::new([(x0, 0.0), (x0 + width, c as f64)], colour.mix(0.45).filled())
                }))
                .map(|s| {
                    s.label(name).legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.mix(0.45).filled())
                    })
                });
        }
        legend(&mut chart);
        let _ = root.present();
    }
    svg
}

/// Firing strength of each of the 27 rules, one row each with its label written across
/// (rotated labels under 27 columns overlap one another and the axis).
pub fn rule_firing(labels: &[String], firing: &[f64]) -> String {
    let mut svg = String::new();
    let rows = firing.len();
    {
        let root = SVGBackend::with_string(&mut svg, (820, 80 + 16 * rows as u32)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let top = firing.iter().copied().fold(0.0f64, f64::max).max(1e-6) * 1.1;
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption("Firing strength of the 27 rules (X Y Z → error)", ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(90)
            .build_cartesian_2d(0f64..top, (0..rows).into_segmented())
        else {
            return svg_fallback("rules");
        };
        // Rule 1 at the top: row k is drawn at rows − 1 − k.
        let label = |v: &SegmentValue<usize>| match v {
            SegmentValue::CenterOf(y) => {
                rows.checked_sub(1 + *y).and_then(|k| labels.get(k)).cloned().unwrap_or_default()
            }
            _ => String::new(),
        };
        let _ = chart
            .configure_mesh()
            .disable_y_mesh()
            .y_labels(rows)
            .y_label_formatter(&label)
            .y_label_style(("monospace", 12))
            .x_desc("firing strength (the share of the prediction each rule carries)")
            .draw();
        let _ = chart.draw_series(firing.iter().enumerate().map(|(k, &w)| {
            let y = rows.saturating_sub(1 + k);
            let mut bar = Rectangle::new(
                [(0.0, SegmentValue::Exact(y)), (w, SegmentValue::Exact(y + 1))],
                RGBColor(120, 60, 170).filled(),
            );
            bar.set_margin(2, 2, 0, 0);
            bar
        }));
        let _ = root.present();
    }
    svg
}

/// |calibrated| / field along the recording: the samples the fit used, those it left
/// out in [`REJECTED`], and the disturbed stretches shaded.
pub fn magnitude_series(along: &[(usize, f64, bool)], n: usize, stretches: &[(usize, usize)]) -> String {
    let finite = || along.iter().map(|p| p.1).filter(|m| m.is_finite());
    let (lo, hi) = finite().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), m| (a.min(m), b.max(m)));
    if !(lo.is_finite() && hi > lo) || n == 0 {
        return svg_fallback("|B| along the recording");
    }
    let pad = 0.05 * (hi - lo);
    let (lo, hi) = (lo - pad, hi + pad);
    // Room above the data for the legend.
    let hi = lo + (hi - lo) / (1.0 - legend_share(2, 220.0));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (820, 300)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption("|calibrated| / field along the recording", ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(0f64..n as f64, lo..hi)
        else {
            return svg_fallback("|B| along the recording");
        };
        let _ = chart
            .configure_mesh()
            .x_desc("sample (0-based, in the file's order)")
            .y_desc("|calibrated| / field")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .draw();
        let _ =
            chart.draw_series(stretches.iter().map(|&(a, b)| {
                Rectangle::new([(a as f64, lo), (b as f64, hi)], REJECTED.mix(0.18).filled())
            }));
        let used: Vec<(f64, f64)> = along.iter().filter(|p| p.2).map(|p| (p.0 as f64, p.1)).collect();
        let left: Vec<(f64, f64)> = along
            .iter()
            .filter(|p| !p.2 && p.1.is_finite())
            .map(|p| (p.0 as f64, p.1.clamp(lo, hi)))
            .collect();
        let blue = RGBColor(30, 90, 200);
        let _ = chart
            .draw_series(thin(&used).map(|p| Circle::new(p, 1, blue.mix(0.6).filled())))
            .map(|s| s.label("fitted").legend(move |(x, y)| Circle::new((x + 7, y), 3, blue.filled())));
        let _ = chart
            .draw_series(thin(&left).map(|p| Circle::new(p, 2, REJECTED.filled())))
            .map(|s| s.label("left out").legend(|(x, y)| Circle::new((x + 7, y), 3, REJECTED.filled())));
        legend(&mut chart);
        let _ = root.present();
    }
    svg
}

/// The deviation curve: each pair's deviation (the reference's heading less the compass's)
/// against the compass's heading, and the fitted curve through them, degrees.
pub fn deviation_curve(pairs: &[(f64, f64)], curve: &[(f64, f64)]) -> String {
    let title = "deviation against the compass's heading";
    let values = pairs.iter().chain(curve).map(|p| p.1).filter(|v| v.is_finite());
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !(lo.is_finite() && hi.is_finite()) {
        return svg_fallback(title);
    }
    let pad = 0.1 * (hi - lo).max(1.0);
    let (lo, hi) = (lo - pad, hi + pad);
    let hi = lo + (hi - lo) / (1.0 - legend_share(2, 220.0));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (820, 320)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let Ok(mut chart) = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 16))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(0f64..360f64, lo..hi)
        else {
            return svg_fallback(title);
        };
        let _ = chart
            .configure_mesh()
            .x_desc("compass heading, degrees")
            .y_desc("deviation, degrees")
            .x_labels(13)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .draw();
        let blue = RGBColor(30, 90, 200);
        let _ = chart
            .draw_series(thin(pairs).map(|p| Circle::new(p, 1, blue.mix(0.5).filled())))
            .map(|s| s.label("pairs").legend(move |(x, y)| Circle::new((x + 7, y), 3, blue.filled())));
        let _ = chart
            .draw_series(LineSeries::new(curve.to_vec(), BLACK.stroke_width(2)))
            .map(|s| s.label("δ(ψ)").legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK)));
        legend(&mut chart);
        let _ = root.present();
    }
    svg
}

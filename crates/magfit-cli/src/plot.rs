//! SVG figures, drawn with plotters. Presentation only: every number comes from the core.

use plotters::prelude::*;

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
        let top = lo * 1.6;
        let _ = chart.draw_series(labels.iter().enumerate().map(|(i, l)| {
            Text::new(format!("label {l}"), ((i + 1) as f64 - 0.3, top), ("sans-serif", 12).into_font())
        }));
        let _ = chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .border_style(BLACK)
            .background_style(WHITE.mix(0.9))
            .draw();
        let _ = root.present();
    }
    svg
}

fn svg_fallback(title: &str) -> String {
    format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"820\" height=\"60\"><text x=\"10\" y=\"30\">{title}: no data</text></svg>")
}

//! Strain time histories as an SVG plot (plotters, no system fonts or libraries needed).

use plotters::prelude::*;

/// Plots `series` (name, values) against `t` into an SVG file.
pub fn strains_svg(path: &std::path::Path, title: &str, t: &[f64], series: &[(String, Vec<f64>)]) -> Result<(), String> {
    bitmap_font(); // ab_glyph lays out even SVG text with a registered font
    let root = SVGBackend::new(path, (960, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (lo, hi) =
        series.iter().flat_map(|(_, v)| v.iter().copied()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let pad = 0.05 * (hi - lo).max(1.0);
    let (t0, t1) = (t.first().copied().unwrap_or(0.0), t.last().copied().unwrap_or(1.0));
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
        .map_err(|e| e.to_string())?;
    chart.configure_mesh().x_desc("time [s]").y_desc("strain [microstrain]").draw().map_err(|e| e.to_string())?;
    let colours = [RED, BLUE, GREEN, MAGENTA, CYAN, BLACK];
    for (k, (name, v)) in series.iter().enumerate() {
        let c = colours[k % colours.len()];
        chart
            .draw_series(LineSeries::new(t.iter().copied().zip(v.iter().copied()), c.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// Grouped bar chart: one group per category, one bar per series, into an SVG file.
pub fn bars_svg(
    path: &std::path::Path,
    title: &str,
    y_desc: &str,
    categories: &[String],
    series: &[(String, Vec<f64>)],
) -> Result<(), String> {
    // ab_glyph lays text out with a registered font; without one the bars are drawn unlabelled
    let text = bitmap_font();
    let root = SVGBackend::new(path, (960, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let vals = series.iter().flat_map(|(_, v)| v.iter().copied()).filter(|v| v.is_finite());
    let (lo, hi) = vals.fold((0.0f64, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
    let pad = 0.08 * (hi - lo).max(1e-9);
    let n = categories.len().max(1);
    let mut builder = ChartBuilder::on(&root);
    builder.margin(12);
    if text {
        builder.caption(title, ("sans-serif", 22)).x_label_area_size(110).y_label_area_size(70);
    }
    let mut chart = builder.build_cartesian_2d(-0.5f64..(n as f64 - 0.5), (lo - pad)..(hi + pad)).map_err(|e| e.to_string())?;
    let cats = categories.to_vec();
    if !text {
        chart.configure_mesh().disable_x_mesh().x_labels(0).y_labels(0).draw().map_err(|e| e.to_string())?;
    } else {
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&move |x| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 {
                    cats.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            })
            .x_label_style(("sans-serif", 13).into_font().transform(FontTransform::Rotate90))
            .y_desc(y_desc)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    let colours = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    let width = 0.8 / series.len().max(1) as f64;
    for (k, (name, v)) in series.iter().enumerate() {
        let c = colours[k % colours.len()];
        let x0 = -0.4 + k as f64 * width;
        chart
            .draw_series(
                v.iter()
                    .enumerate()
                    .filter(|(_, y)| y.is_finite())
                    .map(|(i, &y)| Rectangle::new([(i as f64 + x0, 0.0), (i as f64 + x0 + width, y)], c.mix(0.7).filled())),
            )
            .map_err(|e| e.to_string())?
            .label(name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], c.mix(0.7).filled()));
    }
    if text {
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Registers a system TrueType font for bitmap text (plotters draws no text without one);
/// false when none is found, and the plot is drawn without labels.
fn bitmap_font() -> bool {
    static FONT: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *FONT.get_or_init(|| {
        let paths = [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/TTF/DejaVuSans.ttf",
            "/System/Library/Fonts/Helvetica.ttc",
        ];
        for p in paths {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// Frequency responses side by side (2 rows of 4 panels, log amplitude), as a PNG.
pub fn frf_grid_png(path: &std::path::Path, title: &str, runs: &[(String, crate::viscoelastic::Frf)]) -> Result<(), String> {
    let text = bitmap_font();
    let root = BitMapBackend::new(path, (1600, 820)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = if text { root.titled(title, ("sans-serif", 24)).map_err(|e| e.to_string())? } else { root };
    let cols = 4;
    let rows = runs.len().div_ceil(cols).max(1);
    let panels = root.split_evenly((rows, cols));
    for (panel, (name, frf)) in panels.iter().zip(runs) {
        let lo = frf.accelerance.iter().copied().filter(|v| *v > 0.0).fold(f64::INFINITY, f64::min).max(1e-3);
        let hi = frf.accelerance.iter().copied().fold(0.0, f64::max).max(lo * 10.0);
        let f1 = frf.f_hz.last().copied().unwrap_or(1000.0);
        let mut b = ChartBuilder::on(panel);
        b.margin(10);
        if text {
            b.caption(name, ("sans-serif", 18)).x_label_area_size(30).y_label_area_size(50);
        }
        let mut chart = b.build_cartesian_2d(0.0..f1, (lo * 0.8..hi * 1.5).log_scale()).map_err(|e| e.to_string())?;
        if text {
            chart.configure_mesh().x_labels(5).y_labels(5).draw().map_err(|e| e.to_string())?;
        } else {
            chart.configure_mesh().disable_x_mesh().disable_y_mesh().x_labels(0).y_labels(0).draw().map_err(|e| e.to_string())?;
        }
        chart
            .draw_series(LineSeries::new(frf.f_hz.iter().copied().zip(frf.accelerance.iter().map(|v| v.max(lo))), BLUE.stroke_width(2)))
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

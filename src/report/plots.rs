//! Plots with plotters, SVG (the report's) or PNG by the file's extension: line plots (optionally log y, with a shaded
//! band) and histograms. Text is drawn with DejaVu Sans from the system
//! (Debian `fonts-dejavu-core`), registered once.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::error::{Error, Result};

const FONT_FILES: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// Font sizes in pixels of the 900-pixel-wide plots, which the report
/// shows at their own width (at most the page's): at least 14 px on screen
/// down to a 700-pixel-wide page.
const TITLE_PX: u32 = 26;
const AXIS_PX: u32 = 21;
const LABEL_PX: u32 = 19;

/// A tick label in plain digits, as many decimals as ticks `span` apart
/// need; scientific only far from 1 (below 1e-3 or from 1e5 on).
pub fn plain_tick(value: f64, span: f64) -> String {
    let magnitude = value.abs().max(span.abs());
    if magnitude != 0.0 && !(1e-3..1e5).contains(&magnitude) {
        return format!("{value:.2e}");
    }
    // Ticks are about span/10 apart: enough decimals to tell them apart.
    let step = (span.abs() / 10.0).max(f64::MIN_POSITIVE);
    let decimals = (-step.log10().floor()).clamp(0.0, 8.0) as usize;
    let text = format!("{value:.decimals$}");
    // "-0.000" reads as a value below zero.
    if text.starts_with('-') && text[1..].chars().all(|c| c == '0' || c == '.') {
        text[1..].to_string()
    } else {
        text
    }
}

fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let bytes = FONT_FILES
                .iter()
                .find_map(|f| std::fs::read(f).ok())
                .ok_or("DejaVu Sans not found")?;
            // plotters keeps a font for the whole process.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                .map_err(|_| "DejaVu Sans could not be read".to_string())
        })
        .clone()
        .map_err(|message| Error::Tool {
            program: "talus report".into(),
            message,
            fix: "install the font: sudo apt-get install -y fonts-dejavu-core".into(),
        })
}

/// The colour of an engine's curves, the same in every plot.
pub fn colour(engine: &str) -> RGBColor {
    match engine.split_whitespace().next().unwrap_or("") {
        "liggghts" => RGBColor(31, 119, 180),
        "liggghts-np2" => RGBColor(148, 103, 189),
        "yade" => RGBColor(44, 160, 44),
        "gpu" => RGBColor(255, 127, 14),
        "theory" | "Beverloo" | "Hertz" | "paper" => RGBColor(0, 0, 0),
        // The contact suite's two tangential laws.
        "talus-coulomb" => RGBColor(23, 190, 207),
        _ => RGBColor(214, 39, 40),
    }
}

pub struct Curve {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// (x, lower, upper): an ensemble's band around the curve, shaded in
    /// its colour (empty: none).
    pub spread: Vec<(f64, f64, f64)>,
}

impl Curve {
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>) -> Curve {
        Curve {
            name: name.into(),
            points,
            spread: Vec::new(),
        }
    }
}

pub struct LinePlot<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub log_y: bool,
    pub curves: Vec<Curve>,
    /// A horizontal band (y from, y to), e.g. a threshold's pass region.
    pub band: Option<(f64, f64)>,
    /// Draw markers instead of lines (sparse data such as a history).
    pub markers: bool,
}

fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::io(path, std::io::Error::other(e.to_string()))
}

fn padded(lo: f64, hi: f64, log: bool) -> (f64, f64) {
    if log {
        let (lo, hi) = (lo.max(f64::MIN_POSITIVE), hi.max(f64::MIN_POSITIVE));
        if hi <= lo {
            (lo / 2.0, lo * 2.0)
        } else {
            (lo / 1.5, hi * 1.5)
        }
    } else if hi <= lo {
        // One value: 1 % either side, or 1 unit at zero (a trend's only run
        // at day 0 gets a day either side).
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.01 };
        (lo - d, hi + d)
    } else {
        let d = 0.05 * (hi - lo);
        (lo - d, hi + d)
    }
}

pub fn line_plot(path: &Path, plot: &LinePlot) -> Result<()> {
    register_font()?;
    let keep = |y: f64| y.is_finite() && (!plot.log_y || y > 0.0);
    let points: Vec<(f64, f64)> = plot
        .curves
        .iter()
        .flat_map(|c| {
            c.points
                .iter()
                .copied()
                .chain(c.spread.iter().flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)]))
        })
        .filter(|p| p.0.is_finite() && keep(p.1))
        .chain(
            plot.band
                .into_iter()
                .flat_map(|(a, b)| [(f64::NAN, a), (f64::NAN, b)]),
        )
        .collect();
    let xs = points.iter().map(|p| p.0).filter(|x| x.is_finite());
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    let ys = points.iter().map(|p| p.1).filter(|&y| keep(y));
    let (y0, y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    if !(x0.is_finite() && y0.is_finite()) {
        return Err(plot_error(
            path,
            format!("nothing to plot in `{}`", plot.title),
        ));
    }
    let (x0, x1) = padded(x0, x1, false);
    let (y0, y1) = padded(y0, y1, plot.log_y);
    let ranges = (x0, x1, y0, y1);
    if is_svg(path) {
        draw_line_plot(
            SVGBackend::new(path, SIZE).into_drawing_area(),
            plot,
            &keep,
            ranges,
        )
    } else {
        draw_line_plot(
            BitMapBackend::new(path, SIZE).into_drawing_area(),
            plot,
            &keep,
            ranges,
        )
    }
    .map_err(|e| plot_error(path, e))
}

/// Plots are 900 x 540 pixels (an SVG's user units).
const SIZE: (u32, u32) = (900, 540);

/// Whether `path` asks for SVG (crisp at any zoom; the report's) rather
/// than PNG.
fn is_svg(path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "svg")
}

fn draw_line_plot<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    plot: &LinePlot,
    keep: &dyn Fn(f64) -> bool,
    (x0, x1, y0, y1): (f64, f64, f64, f64),
) -> std::result::Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    // The legend has a column of its own, right of the data.
    let (plot_area, legend_area) = root.split_horizontally(SIZE.0 - LEGEND_PX);
    let mut builder = ChartBuilder::on(&plot_area);
    builder
        .caption(plot.title, ("sans-serif", TITLE_PX))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(90);
    let result = if plot.log_y {
        let mut chart = builder
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(plot.x_label)
            .y_desc(plot.y_label)
            .x_label_formatter(&|x| plain_tick(*x, x1 - x0))
            .y_label_formatter(&|y| format!("{y:.1e}"))
            .label_style(("sans-serif", LABEL_PX))
            .axis_desc_style(("sans-serif", AXIS_PX))
            .draw()
            .map_err(|e| e.to_string())?;
        draw_curves(&mut chart, plot, keep, (x0, x1))
    } else {
        let mut chart = builder
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(plot.x_label)
            .y_desc(plot.y_label)
            .x_label_formatter(&|x| plain_tick(*x, x1 - x0))
            .y_label_formatter(&|y| plain_tick(*y, y1 - y0))
            .label_style(("sans-serif", LABEL_PX))
            .axis_desc_style(("sans-serif", AXIS_PX))
            .draw()
            .map_err(|e| e.to_string())?;
        draw_curves(&mut chart, plot, keep, (x0, x1))
    };
    result?;
    draw_legend(&legend_area, plot)?;
    root.present().map_err(|e| e.to_string())
}

/// Width of the legend's column.
const LEGEND_PX: u32 = 190;

/// One entry per curve (and the pass band), top down, in the legend's
/// column: a sample of its line or marker, then its name.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    plot: &LinePlot,
) -> std::result::Result<(), String> {
    let font = ("sans-serif", LABEL_PX).into_font().color(&BLACK);
    let mut entries: Vec<(String, RGBColor, bool)> = Vec::new();
    if plot.band.is_some() {
        entries.push(("pass band".into(), RGBColor(120, 120, 120), true));
    }
    entries.extend(
        plot.curves
            .iter()
            .map(|c| (c.name.clone(), colour(&c.name), false)),
    );
    for (k, (name, colour, filled)) in entries.into_iter().enumerate() {
        let y = 60 + 28 * k as i32;
        if filled {
            area.draw(&Rectangle::new(
                [(8, y - 6), (32, y + 6)],
                colour.mix(0.3).filled(),
            ))
        } else if plot.markers {
            area.draw(&Circle::new((20, y), 5, colour.filled()))
        } else {
            area.draw(&PathElement::new(
                vec![(8, y), (32, y)],
                colour.stroke_width(3),
            ))
        }
        .map_err(|e| e.to_string())?;
        area.draw(&Text::new(name, (40, y - 10), font.clone()))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

type Chart<'a, DB, Y> =
    ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, Y>>;

fn draw_curves<'a, DB: DrawingBackend + 'a, Y>(
    chart: &mut Chart<'a, DB, Y>,
    plot: &LinePlot,
    keep: &dyn Fn(f64) -> bool,
    (x0, x1): (f64, f64),
) -> std::result::Result<(), String>
where
    Y: Ranged<ValueType = f64>,
{
    if let Some((a, b)) = plot.band {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x0, a), (x1, b)],
                RGBColor(120, 120, 120).mix(0.2).filled(),
            )))
            .map_err(|e| e.to_string())?;
    }
    for c in &plot.curves {
        let colour = colour(&c.name);
        let outline: Vec<(f64, f64)> = c
            .spread
            .iter()
            .map(|&(x, _, hi)| (x, hi))
            .chain(c.spread.iter().rev().map(|&(x, lo, _)| (x, lo)))
            .filter(|p| keep(p.1))
            .collect();
        if outline.len() >= 3 {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline,
                    colour.mix(0.2).filled(),
                )))
                .map_err(|e| e.to_string())?;
        }
        let points: Vec<(f64, f64)> = c.points.iter().copied().filter(|p| keep(p.1)).collect();
        if plot.markers {
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())))
                .map_err(|e| e.to_string())?;
        } else {
            chart
                .draw_series(LineSeries::new(points, colour.stroke_width(2)))
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

/// Histograms of several samples on shared bins, as step outlines.
pub fn histogram(
    path: &Path,
    title: &str,
    x_label: &str,
    samples: &[(String, Vec<f64>)],
    bins: usize,
) -> Result<()> {
    let all = samples.iter().flat_map(|(_, v)| v.iter().copied());
    let (lo, hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if !lo.is_finite() || hi <= lo {
        return Err(plot_error(path, format!("nothing to plot in `{title}`")));
    }
    let width = (hi - lo) / bins as f64;
    let curves = samples
        .iter()
        .map(|(name, values)| {
            let mut counts = vec![0usize; bins];
            for &v in values {
                counts[(((v - lo) / width) as usize).min(bins - 1)] += 1;
            }
            // A step outline: each bin's count held across its width.
            let mut points = Vec::with_capacity(2 * bins);
            for (k, &c) in counts.iter().enumerate() {
                let fraction = c as f64 / values.len().max(1) as f64;
                points.push((lo + k as f64 * width, fraction));
                points.push((lo + (k + 1) as f64 * width, fraction));
            }
            Curve::line(name.clone(), points)
        })
        .collect();
    line_plot(
        path,
        &LinePlot {
            title,
            x_label,
            y_label: "fraction of contacts",
            log_y: false,
            curves,
            band: None,
            markers: false,
        },
    )
}

/// Values of several groups side by side: markers per value, a line per
/// group's mean (curves whose name ends in "mean"), the groups labelled on
/// the x axis at 1, 2, 3.
pub struct StripPlot<'a> {
    pub title: &'a str,
    pub y_label: &'a str,
    pub log_y: bool,
    pub curves: Vec<Curve>,
    pub labels: [&'a str; 3],
}

pub fn strip_plot(path: &Path, plot: &StripPlot) -> Result<()> {
    register_font()?;
    let keep = |y: f64| y.is_finite() && (!plot.log_y || y > 0.0);
    let ys: Vec<f64> = plot
        .curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.1))
        .filter(|&y| keep(y))
        .collect();
    if ys.is_empty() {
        return Err(plot_error(
            path,
            format!("nothing to plot in `{}`", plot.title),
        ));
    }
    let (y0, y1) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| {
            (a.min(y), b.max(y))
        });
    let (y0, y1) = padded(y0, y1, plot.log_y);
    if is_svg(path) {
        draw_strip_plot(
            SVGBackend::new(path, SIZE).into_drawing_area(),
            plot,
            &keep,
            (y0, y1),
        )
    } else {
        draw_strip_plot(
            BitMapBackend::new(path, SIZE).into_drawing_area(),
            plot,
            &keep,
            (y0, y1),
        )
    }
    .map_err(|e| plot_error(path, e))
}

fn draw_strip_plot<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    plot: &StripPlot,
    keep: &dyn Fn(f64) -> bool,
    (y0, y1): (f64, f64),
) -> std::result::Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(plot.title, ("sans-serif", TITLE_PX))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(100);
    let labels = plot.labels;
    let x_label = move |x: &f64| {
        let k = x.round();
        if (x - k).abs() < 1e-6 && (1.0..=3.0).contains(&k) {
            labels[k as usize - 1].to_string()
        } else {
            String::new()
        }
    };
    let result = if plot.log_y {
        let mut chart = builder
            .build_cartesian_2d(0.5..3.5, (y0..y1).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_labels(7)
            .x_label_formatter(&x_label)
            .y_desc(plot.y_label)
            .y_label_formatter(&|y| format!("{y:.2e}"))
            .label_style(("sans-serif", LABEL_PX))
            .axis_desc_style(("sans-serif", AXIS_PX))
            .draw()
            .map_err(|e| e.to_string())?;
        draw_strips(&mut chart, plot, keep)
    } else {
        let mut chart = builder
            .build_cartesian_2d(0.5..3.5, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_labels(7)
            .x_label_formatter(&x_label)
            .y_desc(plot.y_label)
            .y_label_formatter(&|y| plain_tick(*y, y1 - y0))
            .label_style(("sans-serif", LABEL_PX))
            .axis_desc_style(("sans-serif", AXIS_PX))
            .draw()
            .map_err(|e| e.to_string())?;
        draw_strips(&mut chart, plot, keep)
    };
    result?;
    root.present().map_err(|e| e.to_string())
}

fn draw_strips<'a, DB: DrawingBackend + 'a, Y>(
    chart: &mut Chart<'a, DB, Y>,
    plot: &StripPlot,
    keep: &dyn Fn(f64) -> bool,
) -> std::result::Result<(), String>
where
    Y: Ranged<ValueType = f64>,
{
    for c in &plot.curves {
        let colour = colour(&c.name);
        let points: Vec<(f64, f64)> = c.points.iter().copied().filter(|p| keep(p.1)).collect();
        if c.name.ends_with("mean") {
            chart
                .draw_series(LineSeries::new(points, BLACK.stroke_width(3)))
                .map_err(|e| e.to_string())?;
        } else {
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 5, colour.filled())))
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

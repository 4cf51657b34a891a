//! Plots for results directories, each written twice from one drawing: a PNG
//! and, beside it, an SVG (same stem) for papers. Learning curves (success
//! or return over env steps, a mean line with a band over seeds), a grid of
//! such panels (one per task of a sequence, the paper's layout), and
//! success-matrix heatmaps. Env steps are drawn in millions (or thousands)
//! with the unit in the axis label. Text is drawn with the DejaVu Sans font
//! Debian ships (`fonts-dejavu-core`, installed by `scripts/setup.sh`), or the
//! TTF file named by `CRL_PLOT_FONT`; the SVG names the `sans-serif` family.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Errors of plotting.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("no font for plot text: {0} (apt-get install fonts-dejavu-core, or set CRL_PLOT_FONT to a .ttf file)")]
    Font(String),
    #[error("plotting {path}: {message}")]
    Draw { path: PathBuf, message: String },
    #[error("nothing to plot: {0}")]
    Empty(&'static str),
}

pub type Result<T> = std::result::Result<T, Error>;

const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

static FONT: OnceLock<std::result::Result<(), String>> = OnceLock::new();

fn ensure_font() -> Result<()> {
    FONT.get_or_init(|| {
        let path = std::env::var("CRL_PLOT_FONT")
            .ok()
            .or_else(|| FONT_CANDIDATES.iter().find(|p| Path::new(p).exists()).map(|p| p.to_string()))
            .ok_or_else(|| format!("none of {FONT_CANDIDATES:?} exists"))?;
        let bytes = std::fs::read(&path).map_err(|e| format!("{path}: {e}"))?;
        // plotters keeps fonts for the life of the process.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{path} is not a usable TTF font"))
    })
    .clone()
    .map_err(Error::Font)
}

fn draw_err(path: &Path) -> impl Fn(String) -> Error + '_ {
    move |message| Error::Draw { path: path.to_path_buf(), message }
}

/// One named curve of (x, y) points.
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// A line chart of several series (PNG at `path`, SVG beside it).
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    y_range: Option<(f64, f64)>,
) -> Result<()> {
    let bands: Vec<BandSeries> = series
        .iter()
        .map(|s| BandSeries { name: s.name.clone(), points: s.points.iter().map(|&(x, y)| (x, y, y, y)).collect() })
        .collect();
    band_chart(path, title, x_label, y_label, &bands, y_range)
}

/// One named curve with a band: (x, y, low, high) points (e.g. the mean and
/// the min-max over seeds).
#[derive(Debug, Clone)]
pub struct BandSeries {
    pub name: String,
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// A line chart whose series carry a shaded band (drawn where low < high);
/// PNG at `path`, SVG beside it.
pub fn band_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[BandSeries],
    y_range: Option<(f64, f64)>,
) -> Result<()> {
    band_chart_marked(path, title, x_label, y_label, series, y_range, &[])
}

/// Axis numbers as people write them: 1500000 -> "1.5M", 4000 -> "4k",
/// 0.25 -> "0.25", 1 -> "1".
pub fn compact(v: &f64) -> String {
    let a = v.abs();
    if a >= 1e6 {
        format!("{}M", trim(v / 1e6))
    } else if a >= 1e3 {
        format!("{}k", trim(v / 1e3))
    } else {
        trim(*v)
    }
}

fn trim(x: f64) -> String {
    let s = format!("{x:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// How an axis of env steps is drawn: the values divided by `div`, the unit
/// named in the label ("env steps (millions)").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepScale {
    pub div: f64,
    pub unit: &'static str,
}

impl StepScale {
    /// Millions from 1M up, thousands from 1k up, else as they are.
    pub fn for_max(max: f64) -> Self {
        if max >= 1e6 {
            Self { div: 1e6, unit: "millions" }
        } else if max >= 1e3 {
            Self { div: 1e3, unit: "thousands" }
        } else {
            Self { div: 1.0, unit: "" }
        }
    }
    /// `label` with the unit: "env steps" -> "env steps (millions)".
    pub fn label(&self, label: &str) -> String {
        if self.unit.is_empty() {
            label.to_string()
        } else {
            format!("{label} ({})", self.unit)
        }
    }
}

/// Line colours: Okabe and Ito's colour-blind-safe palette, then plotters'.
fn color(i: usize) -> RGBAColor {
    const OKABE_ITO: [(u8, u8, u8); 7] =
        [(0, 114, 178), (213, 94, 0), (0, 158, 115), (204, 121, 167), (230, 159, 0), (86, 180, 233), (0, 0, 0)];
    match OKABE_ITO.get(i) {
        Some(&(r, g, b)) => RGBColor(r, g, b).to_rgba(),
        None => Palette99::pick(i).to_rgba(),
    }
}

/// What one chart (or panel) draws.
struct Chart<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    series: &'a [BandSeries],
    y_range: Option<(f64, f64)>,
    marks: &'a [(f64, String)],
    /// The x axis's range and scale, shared by the panels of a figure.
    x: (f64, f64, StepScale),
    legend: bool,
    /// Font sizes: (title, labels, ticks).
    fonts: (u32, u32, u32),
}

fn x_extent(series: &[BandSeries]) -> Option<(f64, f64, StepScale)> {
    let xs = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    if !x0.is_finite() {
        return None;
    }
    // Steps count from 0: an axis of non-negative x starts there (the first
    // evaluation comes after some training).
    let x0 = x0.min(0.0);
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    Some((x0, x1, StepScale::for_max(x1.abs().max(x0.abs()))))
}

fn err_str<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// The largest font size, from `size` down to 10, at which `text` fits `width`
/// pixels on `area`: a long title (a partial aggregate's "... over 2 seeds of 3 so
/// far") is drawn smaller instead of running off both edges.
fn fitting_size<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, text: &str, size: u32, width: u32) -> u32 {
    (10..=size.max(10))
        .rev()
        .find(|&s| area.estimate_text_size(text, &("sans-serif", s).into_font().into()).is_ok_and(|(w, _)| w <= width))
        .unwrap_or(10)
}

fn draw_chart<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, c: &Chart) -> std::result::Result<(), String> {
    let (x0, x1, sc) = c.x;
    let (x0, x1) = (x0 / sc.div, x1 / sc.div);
    let all = c.series.iter().flat_map(|s| s.points.iter().flat_map(|p| [p.2, p.3]));
    let (y0, y1) = c.y_range.unwrap_or_else(|| {
        let (a, b) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| (a.min(y), b.max(y)));
        let pad = ((b - a) * 0.05).max(1e-9);
        (a - pad, b + pad)
    });
    let (ft, fl, fk) = c.fonts;
    const MARGIN: u32 = 12;
    let ft = fitting_size(area, c.title, ft, area.dim_in_pixel().0.saturating_sub(2 * MARGIN));
    let mut chart = ChartBuilder::on(area)
        .caption(c.title, ("sans-serif", ft))
        .margin(MARGIN)
        .x_label_area_size(fl * 3)
        .y_label_area_size(fl * 4)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err_str)?;
    let grid = RGBColor(225, 225, 225);
    chart
        .configure_mesh()
        .x_desc(sc.label(c.x_label))
        .y_desc(c.y_label)
        .x_labels(8)
        .y_labels(6)
        .x_label_formatter(&|v| trim(*v))
        .y_label_formatter(&compact)
        .bold_line_style(grid.stroke_width(1))
        .light_line_style(TRANSPARENT)
        .axis_desc_style(("sans-serif", fl))
        .label_style(("sans-serif", fk))
        .draw()
        .map_err(err_str)?;
    let grey = RGBColor(110, 110, 110);
    // A mark's label goes on the first of up to 3 rows under the top where it
    // clears the labels before it (width estimated from the font size), so the
    // names of short tasks in a long sequence stay readable.
    let mut row_ends: [i32; 3] = [i32::MIN; 3];
    let row_height = (y1 - y0) * (f64::from(fk) * 1.2) / f64::from(chart.plotting_area().dim_in_pixel().1.max(1));
    for (x, label) in c.marks.iter().map(|(x, l)| (x / sc.div, l)).filter(|(x, _)| (x0..=x1).contains(x)) {
        let steps = 40;
        let dashes = (0..steps).step_by(2).map(|k| {
            let a = y0 + (y1 - y0) * k as f64 / steps as f64;
            let b = y0 + (y1 - y0) * (k + 1) as f64 / steps as f64;
            PathElement::new(vec![(x, a), (x, b)], grey.stroke_width(1))
        });
        chart.draw_series(dashes).map_err(err_str)?;
        let left = chart.backend_coord(&(x, y1)).0;
        let width = (f64::from(fk) * 0.55 * (label.chars().count() + 1) as f64) as i32;
        let row = (0..row_ends.len())
            .find(|&r| left > row_ends[r] + 2)
            .unwrap_or_else(|| (0..row_ends.len()).min_by_key(|&r| row_ends[r]).unwrap_or(0));
        row_ends[row] = left + width;
        let y = y1 - (y1 - y0) * 0.005 - row_height * row as f64;
        let text = Text::new(format!(" {label}"), (x, y), ("sans-serif", fk).into_font().color(&grey));
        chart.draw_series(std::iter::once(text)).map_err(err_str)?;
    }
    // Bands first, so every line is drawn over every band.
    for (i, s) in c.series.iter().enumerate() {
        if s.points.iter().any(|p| p.2 < p.3) {
            let mut poly: Vec<(f64, f64)> = s.points.iter().map(|p| (p.0 / sc.div, p.3)).collect();
            poly.extend(s.points.iter().rev().map(|p| (p.0 / sc.div, p.2)));
            chart.draw_series(std::iter::once(Polygon::new(poly, color(i).mix(0.15).filled()))).map_err(err_str)?;
        }
    }
    for (i, s) in c.series.iter().enumerate() {
        let col = color(i);
        let line = chart
            .draw_series(LineSeries::new(s.points.iter().map(|p| (p.0 / sc.div, p.1)), col.stroke_width(2)))
            .map_err(err_str)?;
        if !s.name.is_empty() {
            line.label(s.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(3)));
        }
        // Points only where they are few enough to read (the evaluations of a short run).
        if s.points.len() <= 30 {
            chart
                .draw_series(s.points.iter().map(|p| Circle::new((p.0 / sc.div, p.1), 3, col.filled())))
                .map_err(err_str)?;
        }
    }
    if c.legend && c.series.iter().any(|s| !s.name.is_empty()) {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", fk))
            .draw()
            .map_err(err_str)?;
    }
    Ok(())
}

/// Draws `$draw(&root)` onto a PNG at `$path` and an SVG beside it, `$size` pixels.
macro_rules! png_and_svg {
    ($path:expr, $size:expr, $draw:expr) => {{
        let path: &Path = $path;
        let err = draw_err(path);
        {
            let root = BitMapBackend::new(path, $size).into_drawing_area();
            root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
            $draw(&root).map_err(|e: String| err(e))?;
            root.present().map_err(|e| err(e.to_string()))?;
        }
        let svg = path.with_extension("svg");
        {
            let root = SVGBackend::new(&svg, $size).into_drawing_area();
            root.fill(&WHITE).map_err(|e| draw_err(&svg)(e.to_string()))?;
            $draw(&root).map_err(|e: String| draw_err(&svg)(e))?;
            root.present().map_err(|e| draw_err(&svg)(e.to_string()))?;
        }
        Ok(())
    }};
}

/// [`band_chart`] with dashed vertical marks at `marks` (x, label), e.g. where
/// each task of a sequence starts, the label at the top.
#[allow(clippy::too_many_arguments)]
pub fn band_chart_marked(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[BandSeries],
    y_range: Option<(f64, f64)>,
    marks: &[(f64, String)],
) -> Result<()> {
    ensure_font()?;
    let x = x_extent(series).ok_or(Error::Empty("no points in any series"))?;
    let chart = Chart { title, x_label, y_label, series, y_range, marks, x, legend: true, fonts: (22, 16, 14) };
    png_and_svg!(path, (900, 560), |root: &DrawingArea<_, Shift>| draw_chart(root, &chart))
}

/// One panel of [`panels`]: a title and its series.
#[derive(Debug, Clone)]
pub struct Panel {
    pub title: String,
    pub series: Vec<BandSeries>,
}

/// A figure of panels side by side (`columns` per row), all on one x range,
/// under one title, the legend in the first panel: e.g. one panel per task
/// of a sequence with one line per method. PNG at `path`, SVG beside it.
#[allow(clippy::too_many_arguments)]
pub fn panels(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    panels: &[Panel],
    columns: usize,
    y_range: Option<(f64, f64)>,
    marks: &[(f64, String)],
) -> Result<()> {
    ensure_font()?;
    let every: Vec<BandSeries> = panels.iter().flat_map(|p| p.series.iter().cloned()).collect();
    let x = x_extent(&every).ok_or(Error::Empty("no points in any panel"))?;
    let cols = columns.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(cols);
    let (w, h) = (430 * cols as u32, 340 * rows as u32 + 50);
    png_and_svg!(path, (w, h), |root: &DrawingArea<_, Shift>| -> std::result::Result<(), String> {
        let size = fitting_size(root, title, 24, w.saturating_sub(24));
        let root = root.titled(title, ("sans-serif", size)).map_err(err_str)?;
        let areas = root.split_evenly((rows, cols));
        for (k, (p, area)) in panels.iter().zip(areas.iter()).enumerate() {
            let c = Chart {
                title: &p.title,
                x_label,
                y_label,
                series: &p.series,
                y_range,
                marks,
                x,
                legend: k == 0,
                fonts: (18, 14, 12),
            };
            draw_chart(area, &c)?;
        }
        Ok(())
    })
}

/// A heatmap of a matrix with values in [0, 1] (NaN cells are left grey), with
/// row and column labels and the value written in each cell. PNG at `path`,
/// SVG beside it.
pub fn heatmap(
    path: &Path,
    title: &str,
    row_labels: &[String],
    col_labels: &[String],
    values: &[Vec<f64>],
) -> Result<()> {
    ensure_font()?;
    if values.is_empty() || col_labels.is_empty() {
        return Err(Error::Empty("empty matrix"));
    }
    let (rows, cols) = (values.len(), col_labels.len());
    let cell = 64i32;
    let (left, top) = (190i32, 60i32);
    let width = (left + cell * cols as i32 + 20) as u32;
    let height = (top + cell * rows as i32 + 170) as u32;
    png_and_svg!(path, (width.max(420), height), |root: &DrawingArea<_, Shift>| -> std::result::Result<(), String> {
        root.draw(&Text::new(title.to_string(), (10, 15), ("sans-serif", 22))).map_err(err_str)?;
        for (r, row) in values.iter().enumerate() {
            for c in 0..cols {
                let v = row.get(c).copied().unwrap_or(f64::NAN);
                let fill = if v.is_finite() {
                    let t = v.clamp(0.0, 1.0);
                    RGBColor(
                        (255.0 * (1.0 - t)) as u8,
                        (90.0 + 120.0 * t) as u8,
                        (255.0 * (1.0 - t) * 0.6 + 60.0) as u8,
                    )
                } else {
                    RGBColor(220, 220, 220)
                };
                let (x, y) = (left + c as i32 * cell, top + r as i32 * cell);
                root.draw(&Rectangle::new([(x, y), (x + cell - 2, y + cell - 2)], fill.filled())).map_err(err_str)?;
                if v.is_finite() {
                    root.draw(&Text::new(format!("{v:.2}"), (x + 14, y + 24), ("sans-serif", 16))).map_err(err_str)?;
                }
            }
            let label = row_labels.get(r).cloned().unwrap_or_default();
            root.draw(&Text::new(label, (8, top + r as i32 * cell + 24), ("sans-serif", 14))).map_err(err_str)?;
        }
        for (c, label) in col_labels.iter().enumerate() {
            let style = TextStyle::from(("sans-serif", 14).into_font()).transform(FontTransform::Rotate90);
            root.draw(&Text::new(label.clone(), (left + c as i32 * cell + 24, top + rows as i32 * cell + 8), style))
                .map_err(err_str)?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The texts an SVG draws, in order.
    fn texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .filter_map(|t| Some(t.split_once('>')?.1.split("</text>").next()?.trim().to_string()))
            .collect()
    }

    fn is_png(path: &Path) -> bool {
        std::fs::read(path).map(|b| b.len() > 1000 && b.starts_with(b"\x89PNG")).unwrap_or(false)
    }

    #[test]
    fn axis_numbers_are_compact() {
        let got: Vec<String> =
            [0.0, 0.25, 1.0, 4000.0, 1_500_000.0, 3_000_000.0, -2000.0, 12_345.0].iter().map(compact).collect();
        assert_eq!(got, ["0", "0.25", "1", "4k", "1.5M", "3M", "-2k", "12.35k"]);
    }

    #[test]
    fn line_chart_writes_a_png() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("c.png");
        let s = Series {
            name: "sac".into(),
            points: (0..10).map(|i| (i as f64 * 1e4, (i as f64 / 9.0).powi(2))).collect(),
        };
        line_chart(&p, "success", "env steps", "success rate", &[s], Some((0.0, 1.0))).expect("plot");
        assert!(is_png(&p));
        // The SVG beside it: the same text, env steps in thousands, 0-90k drawn as 0..90.
        let svg = std::fs::read_to_string(p.with_extension("svg")).expect("svg beside the png");
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        let t = texts(&svg);
        for want in ["success", "env steps (thousands)", "success rate", "sac", "80"] {
            assert!(t.iter().any(|x| x == want), "{want} missing from {t:?}");
        }
    }

    #[test]
    fn a_long_title_is_drawn_smaller_to_fit_and_a_short_one_is_not() {
        ensure_font().expect("font");
        let mut buf = vec![0u8; 900 * 560 * 3];
        let area = BitMapBackend::with_buffer(&mut buf, (900, 560)).into_drawing_area();
        let width =
            |t: &str, s: u32| area.estimate_text_size(t, &("sans-serif", s).into_font().into()).expect("size").0;
        let short = "fig1_ppo: online learner, over 3 seeds";
        assert_eq!(fitting_size(&area, short, 22, 876), 22);
        let long = "fig1_sac: online learner on the task being trained, mean, band min-max over 2 seeds of 3 so far";
        assert!(width(long, 22) > 876, "the case must overflow at 22 to test anything");
        let s = fitting_size(&area, long, 22, 876);
        assert!(s < 22 && width(long, s) <= 876 && width(long, s + 1) > 876, "size {s}");
        // Nothing fits: the floor, not a vanishing title.
        assert_eq!(fitting_size(&area, long, 22, 5), 10);
    }

    #[test]
    fn steps_are_drawn_in_millions_or_thousands() {
        assert_eq!(StepScale::for_max(9e6).label("env steps"), "env steps (millions)");
        assert_eq!(StepScale::for_max(4000.0).div, 1e3);
        assert_eq!(StepScale::for_max(500.0).label("env steps"), "env steps");
    }

    #[test]
    fn panels_share_one_figure_and_one_legend() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("tasks.png");
        let band = |k: f64| (0..5).map(|i| (i as f64 * 1e6, k, (k - 0.1).max(0.0), k + 0.1)).collect::<Vec<_>>();
        let panel = |t: &str| Panel {
            title: t.into(),
            series: vec![
                BandSeries { name: "finetune".into(), points: band(0.2) },
                BandSeries { name: "rnd".into(), points: band(0.8) },
            ],
        };
        let ps = [panel("sweep-into"), panel("push-wall"), panel("window-close")];
        let marks = [(0.0, "sweep-into".to_string()), (3e6, "push-wall".to_string())];
        panels(&p, "fig1", "env steps", "success rate", &ps, 3, Some((0.0, 1.0)), &marks).expect("plot");
        assert!(is_png(&p));
        let svg = std::fs::read_to_string(p.with_extension("svg")).expect("svg");
        let t = texts(&svg);
        for want in ["fig1", "push-wall", "window-close", "env steps (millions)"] {
            assert!(t.iter().any(|x| x == want), "{want} missing from {t:?}");
        }
        // The legend once, in the first panel.
        assert_eq!(t.iter().filter(|x| *x == "finetune").count(), 1, "one legend: {t:?}");
    }

    #[test]
    fn heatmap_writes_a_png() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("h.png");
        let labels: Vec<String> = ["a", "b"].iter().map(|s| s.to_string()).collect();
        heatmap(&p, "R", &labels, &labels, &[vec![1.0, f64::NAN], vec![0.5, 0.9]]).expect("plot");
        assert!(is_png(&p));
        let svg = std::fs::read_to_string(p.with_extension("svg")).expect("svg");
        let t = texts(&svg);
        assert!(t.contains(&"0.50".to_string()) && t.contains(&"0.90".to_string()), "{t:?}");
    }

    #[test]
    fn empty_input_is_an_error() {
        let dir = tempfile::tempdir().expect("tmp");
        let err =
            line_chart(&dir.path().join("x.png"), "t", "x", "y", &[], None).expect_err("an empty chart is refused");
        assert!(matches!(err, Error::Empty(_)));
    }
}

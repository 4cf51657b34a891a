//! PNG plots for results directories: learning curves (success or return over
//! env steps) and success-matrix heatmaps. Text is drawn with the DejaVu Sans
//! font Debian ships (`fonts-dejavu-core`, installed by `scripts/setup.sh`), or the
//! TTF file named by `CRL_PLOT_FONT`.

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

/// A line chart of several series, written as PNG.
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

/// A line chart whose series carry a shaded band (drawn where low < high),
/// written as PNG.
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
    fn trim(x: f64) -> String {
        let s = format!("{x:.2}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
    let a = v.abs();
    if a >= 1e6 {
        format!("{}M", trim(v / 1e6))
    } else if a >= 1e3 {
        format!("{}k", trim(v / 1e3))
    } else {
        trim(*v)
    }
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
    let all: Vec<(f64, f64)> =
        series.iter().flat_map(|s| s.points.iter().flat_map(|p| [(p.0, p.2), (p.0, p.3)])).collect();
    if all.is_empty() {
        return Err(Error::Empty("no points in any series"));
    }
    let (x0, x1) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (y0, y1) = y_range.unwrap_or_else(|| {
        let (a, b) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
        let pad = ((b - a) * 0.05).max(1e-9);
        (a - pad, b + pad)
    });
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    let err = draw_err(path);
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&compact)
        .y_label_formatter(&compact)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for (x, label) in marks.iter().filter(|(x, _)| (x0..=x1).contains(x)) {
        let grey = RGBColor(90, 90, 90);
        let steps = 40;
        let dashes = (0..steps).step_by(2).map(|k| {
            let a = y0 + (y1 - y0) * k as f64 / steps as f64;
            let b = y0 + (y1 - y0) * (k + 1) as f64 / steps as f64;
            PathElement::new(vec![(*x, a), (*x, b)], grey.stroke_width(1))
        });
        chart.draw_series(dashes).map_err(|e| err(e.to_string()))?;
        let text =
            Text::new(format!(" {label}"), (*x, y1 - (y1 - y0) * 0.005), ("sans-serif", 13).into_font().color(&grey));
        chart.draw_series(std::iter::once(text)).map_err(|e| err(e.to_string()))?;
    }
    for (i, s) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        if s.points.iter().any(|p| p.2 < p.3) {
            let mut poly: Vec<(f64, f64)> = s.points.iter().map(|p| (p.0, p.3)).collect();
            poly.extend(s.points.iter().rev().map(|p| (p.0, p.2)));
            chart
                .draw_series(std::iter::once(Polygon::new(poly, color.mix(0.2).filled())))
                .map_err(|e| err(e.to_string()))?;
        }
        chart
            .draw_series(LineSeries::new(s.points.iter().map(|p| (p.0, p.1)), color.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label(s.name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        chart
            .draw_series(s.points.iter().map(|p| Circle::new((p.0, p.1), 3, color.filled())))
            .map_err(|e| err(e.to_string()))?;
    }
    if series.len() > 1 || !series[0].name.is_empty() {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| err(e.to_string()))?;
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

/// A heatmap of a matrix with values in [0, 1] (NaN cells are left grey), with
/// row and column labels and the value written in each cell.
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
    let err = draw_err(path);
    let cell = 64i32;
    let (left, top) = (190i32, 60i32);
    let width = (left + cell * cols as i32 + 20) as u32;
    let height = (top + cell * rows as i32 + 170) as u32;
    let root = BitMapBackend::new(path, (width.max(420), height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    root.draw(&Text::new(title.to_string(), (10, 15), ("sans-serif", 22))).map_err(|e| err(e.to_string()))?;
    for (r, row) in values.iter().enumerate() {
        for c in 0..cols {
            let v = row.get(c).copied().unwrap_or(f64::NAN);
            let color = if v.is_finite() {
                let t = v.clamp(0.0, 1.0);
                RGBColor((255.0 * (1.0 - t)) as u8, (90.0 + 120.0 * t) as u8, (255.0 * (1.0 - t) * 0.6 + 60.0) as u8)
            } else {
                RGBColor(220, 220, 220)
            };
            let (x, y) = (left + c as i32 * cell, top + r as i32 * cell);
            root.draw(&Rectangle::new([(x, y), (x + cell - 2, y + cell - 2)], color.filled()))
                .map_err(|e| err(e.to_string()))?;
            if v.is_finite() {
                root.draw(&Text::new(format!("{v:.2}"), (x + 14, y + 24), ("sans-serif", 16)))
                    .map_err(|e| err(e.to_string()))?;
            }
        }
        let label = row_labels.get(r).cloned().unwrap_or_default();
        root.draw(&Text::new(label, (8, top + r as i32 * cell + 24), ("sans-serif", 14)))
            .map_err(|e| err(e.to_string()))?;
    }
    for (c, label) in col_labels.iter().enumerate() {
        let style = TextStyle::from(("sans-serif", 14).into_font()).transform(FontTransform::Rotate90);
        root.draw(&Text::new(label.clone(), (left + c as i32 * cell + 24, top + rows as i32 * cell + 8), style))
            .map_err(|e| err(e.to_string()))?;
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
    }

    #[test]
    fn heatmap_writes_a_png() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("h.png");
        let labels: Vec<String> = ["a", "b"].iter().map(|s| s.to_string()).collect();
        heatmap(&p, "R", &labels, &labels, &[vec![1.0, f64::NAN], vec![0.5, 0.9]]).expect("plot");
        assert!(is_png(&p));
    }

    #[test]
    fn empty_input_is_an_error() {
        let dir = tempfile::tempdir().expect("tmp");
        let err = line_chart(&dir.path().join("x.png"), "t", "x", "y", &[], None).unwrap_err();
        assert!(matches!(err, Error::Empty(_)));
    }
}

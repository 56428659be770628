//! Figures (plotters, PNG and SVG) with a font shipped in the repository, so that they
//! render the same on any machine (no fontconfig, no system fonts).

use hil_common::hist::LatencyHist;
use hil_common::metrics::TickRecord;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// DejaVu Sans (its licence, assets/DejaVuSans.LICENSE, allows shipping it).
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
/// The family every figure uses.
pub const FAMILY: &str = "sans-serif";

/// The one PNG+SVG writer: `$draw(root, args...)` drawn into a PNG and an SVG of
/// `$size` pixels, with the shipped font registered, each through [`atomically`].
#[macro_export]
macro_rules! png_and_svg {
    ($draw:ident, $size:expr, $png:expr, $svg:expr $(, $arg:expr)*) => {{
        $crate::plot::register_font();
        $crate::plot::atomically(std::path::Path::new(&$png), |part| {
            $draw(&plotters::prelude::BitMapBackend::new(part, $size).into_drawing_area() $(, $arg)*)
        })?;
        $crate::plot::atomically(std::path::Path::new(&$svg), |part| {
            $draw(&plotters::prelude::SVGBackend::new(part, $size).into_drawing_area() $(, $arg)*)
        })?;
        Ok(())
    }};
}

/// Writes the figure `path` by `draw` into a hidden file beside it (its extension kept,
/// which names the format), renamed to `path` once whole: on a full disk no torn figure
/// is left where a reader would take it for a result, and the error names the file.
pub fn atomically(path: &Path, draw: impl FnOnce(&Path) -> anyhow::Result<()>) -> anyhow::Result<()> {
    use anyhow::Context;
    let name = |p: &Path, f: fn(&Path) -> Option<&std::ffi::OsStr>| f(p).map(|s| s.to_string_lossy().into_owned());
    let (stem, ext) =
        (name(path, Path::file_stem).unwrap_or_default(), name(path, Path::extension).unwrap_or_default());
    // this process's and this call's own: two writers of one figure never share a part
    static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let part = path.with_file_name(format!(".{stem}-part-{}-{call}.{ext}", std::process::id()));
    let written = draw(&part).and_then(|()| Ok(std::fs::rename(&part, path)?));
    if written.is_err() {
        let _ = std::fs::remove_file(&part);
    }
    written.with_context(|| format!("writing the figure {}", path.display()))
}

/// Registers the shipped font (once).
pub fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// Colours of the lines of one panel.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// The legend of a chart, in the figures' one style.
pub fn draw_legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(position)
        .label_font((FAMILY, 13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// L2 statistics of one group of runs (figure 8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct L2Stats {
    pub mean: f64,
    pub sd: f64,
    pub min: f64,
    pub max: f64,
}

impl L2Stats {
    pub fn of(xs: &[f64]) -> L2Stats {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let sd =
            if xs.len() > 1 { (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
        L2Stats {
            mean,
            sd,
            min: xs.iter().copied().fold(f64::INFINITY, f64::min),
            max: xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// Size of the per-run figures (px): 700 px high for two joints, 300 px more a joint.
fn run_figure_size(joints: usize) -> (u32, u32) {
    (1100, 100 + 300 * joints.max(2) as u32)
}

/// The joints of a run's records (2 when there are none).
fn joints_of(tr: &[TickRecord]) -> usize {
    tr.first().map_or(2, |r| r.error_true_rad_s.len()).max(1)
}

fn draw_errors<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, tr: &[TickRecord], title: &str) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(40);
    head.draw_text(title, &(FAMILY, 20).into_font().color(&BLACK), (20, 10))?;
    let t_max = tr.last().map(|r| r.t_s).unwrap_or(1.0).max(1e-3);
    for (j, area) in body.split_evenly((joints_of(tr), 1)).iter().enumerate() {
        let ys: Vec<f64> = tr
            .iter()
            .flat_map(|r| [r.error_true_rad_s[j], r.error_measured_rad_s[j]])
            .filter(|v| v.is_finite())
            .collect();
        let lim = ys.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-6) * 1.1;
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t_max, -lim..lim)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(format!("joint {} error qd' - q' (rad/s)", j + 1))
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 14))
            .draw()?;
        chart
            .draw_series(LineSeries::new(
                tr.iter().map(|r| (r.t_s, r.error_true_rad_s[j])),
                PALETTE[0].stroke_width(1),
            ))?
            .label("true velocity error")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], PALETTE[0].stroke_width(2)));
        chart
            .draw_series(LineSeries::new(
                tr.iter().filter(|r| r.error_measured_rad_s[j].is_finite()).map(|r| (r.t_s, r.error_measured_rad_s[j])),
                PALETTE[1].mix(0.6).stroke_width(1),
            ))?
            .label("error the controller saw (backward difference)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], PALETTE[1].stroke_width(2)));
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    root.present()?;
    Ok(())
}

/// Per-joint velocity error over time (the paper's figures 5-7).
pub fn error_figure(tr: &[TickRecord], title: &str, png: &Path, svg: &Path) -> anyhow::Result<()> {
    crate::png_and_svg!(draw_errors, run_figure_size(joints_of(tr)), png, svg, tr, title)
}

fn draw_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    bars: &[(String, L2Stats)],
    runs: u64,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let y_max = bars.iter().map(|(_, s)| s.max).fold(0.0, f64::max) * 1.2;
    let n = bars.len() as f64;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!("Figure 8: L2_T of the true velocity error, mean of {runs} runs, bars = min..max"),
            (FAMILY, 18),
        )
        .margin(16)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..n, 0.0..y_max.max(1e-6))?;
    let names: Vec<String> = bars.iter().map(|(l, _)| l.clone()).collect();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(bars.len() * 2 + 1)
        .x_label_formatter(&|x| {
            let i = x.floor() as usize;
            if (x - x.floor() - 0.5).abs() < 0.26 { names.get(i).cloned().unwrap_or_default() } else { String::new() }
        })
        .y_desc("L2_T (rad/s)")
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 14))
        .draw()?;
    for (i, (_, s)) in bars.iter().enumerate() {
        let x = i as f64;
        let color = PALETTE[i % PALETTE.len()];
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x + 0.25, 0.0), (x + 0.75, s.mean)],
            color.mix(0.7).filled(),
        )))?;
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x + 0.5, s.min), (x + 0.5, s.max)],
            BLACK.stroke_width(2),
        )))?;
        for y in [s.min, s.max] {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x + 0.42, y), (x + 0.58, y)],
                BLACK.stroke_width(2),
            )))?;
        }
    }
    root.present()?;
    Ok(())
}

/// L2 mean and spread per controller (the paper's figure 8).
pub fn l2_bars(bars: &[(String, L2Stats)], runs: u64, png: &Path, svg: &Path) -> anyhow::Result<()> {
    crate::png_and_svg!(draw_bars, (900, 600), png, svg, bars, runs)
}

fn draw_hists<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    hists: &[(&str, &LatencyHist)],
    title: &str,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(40);
    head.draw_text(title, &(FAMILY, 20).into_font().color(&BLACK), (20, 10))?;
    for (i, (area, (name, h))) in body.split_evenly((1, hists.len().max(1))).iter().zip(hists).enumerate() {
        let p = h.percentiles_us();
        // 100 buckets up to the 99.9th percentile's range; the tail beyond is summed into the last
        let top = (p.p99 * 1.5).max(p.p50 * 2.0).max(1.0);
        let width = top / 100.0;
        let mut bins = vec![0u64; 101];
        for (edge, n) in h.buckets_us(width) {
            bins[((edge / width) as usize).min(100)] += n;
        }
        let y_max = bins.iter().copied().max().unwrap_or(1).max(1) as f64 * 1.1;
        let mut chart = ChartBuilder::on(area)
            .caption(
                if h.is_empty() {
                    format!("{name}: not measured in this clock")
                } else {
                    format!("{name}: p50 {:.0} us, p99 {:.0} us, max {:.0} us", p.p50, p.p99, p.max)
                },
                (FAMILY, 15),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..top + width, 0.0..y_max)?;
        chart
            .configure_mesh()
            .x_desc("us (last bar: all beyond)")
            .y_desc("count")
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 14))
            .draw()?;
        let color = PALETTE[i % PALETTE.len()];
        chart.draw_series(bins.iter().enumerate().map(|(b, n)| {
            let x = b as f64 * width;
            Rectangle::new([(x, 0.0), (x + width, *n as f64)], color.filled())
        }))?;
    }
    root.present()?;
    Ok(())
}

/// Histograms of a run's timing (round trip, tick jitter, compute time).
pub fn timing_figure(hists: &[(&str, &LatencyHist)], title: &str, png: &Path, svg: &Path) -> anyhow::Result<()> {
    crate::png_and_svg!(draw_hists, (1500, 500), png, svg, hists, title)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A figure whose drawing fails (a full disk) leaves neither a torn file nor its
    /// part behind, and the error names the figure; one drawn whole lands at its path,
    /// drawn into a file of the same extension (which names the image format).
    #[test]
    fn a_figure_is_written_whole_or_not_at_all() {
        let dir = std::env::temp_dir().join(format!("hil-plot-atomic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("figure5.png");
        let e = atomically(&path, |part| {
            std::fs::write(part, b"torn")?;
            anyhow::bail!("No space left on device")
        })
        .unwrap_err();
        let e = format!("{e:#}");
        assert!(e.contains("figure5.png") && e.contains("No space left"), "{e}");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "nothing left behind");
        atomically(&path, |part| {
            assert_eq!(part.extension(), Some("png".as_ref()));
            Ok(std::fs::write(part, b"whole")?)
        })
        .unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"whole");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "the figure alone");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

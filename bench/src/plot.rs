//! Figures (plotters, PNG and SVG) with a font shipped in the repository, so that they
//! render the same on any machine (no fontconfig, no system fonts).

use crate::sweep::{Row, curves};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// DejaVu Sans (its licence, assets/DejaVuSans.LICENSE, allows shipping it).
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// Colours of the lines of one panel.
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Figure size (px).
const SWEEP_SIZE: (u32, u32) = (1500, 520);

fn draw_sweep<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, rows: &[Row]) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let all = curves(rows);
    let mut laws: Vec<String> = all.iter().map(|(k, _)| k.0.clone()).collect();
    laws.dedup();
    let x_max = rows.iter().map(|r| r.delay_us / 1e3).fold(0.0, f64::max).max(1e-3);
    let y_max = rows.iter().map(|r| r.l2_true_rad_s).filter(|v| v.is_finite()).fold(0.0, f64::max) * 1.1;
    let y_max = if y_max > 0.0 { y_max } else { 1.0 };
    let (title, body) = root.split_vertically(40);
    title.draw_text(
        "L2_T (eq. 24, true velocity error) against one-way sensor-link delay; mean over seeds, bars = min..max; x = stopped tracking",
        &(FAMILY, 18).into_font().color(&BLACK),
        (20, 12),
    )?;
    let panels = body.split_evenly((1, laws.len().max(1)));
    for (panel, law) in panels.iter().zip(&laws) {
        let mut chart = ChartBuilder::on(panel)
            .caption(law, (FAMILY, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..x_max * 1.02, 0.0..y_max)?;
        chart
            .configure_mesh()
            .x_desc("sensor-link delay (ms)")
            .y_desc("L2_T (rad/s)")
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 14))
            .draw()?;
        for (i, ((_, jitter_us, loss), stats)) in all.iter().filter(|(k, _)| &k.0 == law).enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let label = format!("jitter {:.1} ms, loss {:.1} %", jitter_us / 1e3, loss * 100.0);
            chart
                .draw_series(LineSeries::new(stats.iter().map(|s| (s.delay_ms, s.mean)), color.stroke_width(2)))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
            chart.draw_series(
                stats
                    .iter()
                    .map(|s| PathElement::new(vec![(s.delay_ms, s.min), (s.delay_ms, s.max)], color.stroke_width(1))),
            )?;
            chart.draw_series(stats.iter().map(|s| Circle::new((s.delay_ms, s.mean), 3, color.filled())))?;
            // where the controller first stopped tracking (watchdog, saturation, cut short)
            if let Some(s) = stats.iter().find(|s| s.lost_tracking) {
                chart.draw_series(std::iter::once(Cross::new(
                    (s.delay_ms, s.mean.min(y_max)),
                    9,
                    color.stroke_width(3),
                )))?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font((FAMILY, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// Draws the sweep's curves into a PNG and an SVG.
pub fn sweep_figure(rows: &[Row], png: &Path, svg: &Path) -> anyhow::Result<()> {
    register_font();
    draw_sweep(&BitMapBackend::new(png, SWEEP_SIZE).into_drawing_area(), rows)?;
    draw_sweep(&SVGBackend::new(svg, SWEEP_SIZE).into_drawing_area(), rows)?;
    Ok(())
}

/// Size of the per-run figures (px).
const RUN_FIGURE_SIZE: (u32, u32) = (1100, 700);

fn draw_errors<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    tr: &[crate::trial::TickRecord],
    title: &str,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(40);
    head.draw_text(title, &(FAMILY, 20).into_font().color(&BLACK), (20, 10))?;
    let t_max = tr.last().map(|r| r.t_s).unwrap_or(1.0).max(1e-3);
    for (j, area) in body.split_evenly((2, 1)).iter().enumerate() {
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
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FAMILY, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// Per-joint velocity error over time (the paper's figures 5-7).
pub fn error_figure(tr: &[crate::trial::TickRecord], title: &str, png: &Path, svg: &Path) -> anyhow::Result<()> {
    register_font();
    draw_errors(&BitMapBackend::new(png, RUN_FIGURE_SIZE).into_drawing_area(), tr, title)?;
    draw_errors(&SVGBackend::new(svg, RUN_FIGURE_SIZE).into_drawing_area(), tr, title)?;
    Ok(())
}

fn draw_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    bars: &[(String, crate::paper::L2Stats)],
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
pub fn l2_bars(bars: &[(String, crate::paper::L2Stats)], runs: u64, png: &Path, svg: &Path) -> anyhow::Result<()> {
    register_font();
    draw_bars(&BitMapBackend::new(png, (900, 600)).into_drawing_area(), bars, runs)?;
    draw_bars(&SVGBackend::new(svg, (900, 600)).into_drawing_area(), bars, runs)?;
    Ok(())
}

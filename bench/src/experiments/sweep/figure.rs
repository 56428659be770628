//! The sweep's figure: L2 against delay, one panel per controller (the shared font,
//! colours and legend style are the monitor's).

use super::{Row, curves};
use hil_monitor::plot::{FAMILY, PALETTE, draw_legend};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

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
            draw_prediction(&mut chart, stats, color, y_max)?;
            // where the controller first stopped tracking (watchdog, saturation, cut short)
            if let Some(s) = stats.iter().find(|s| s.lost_tracking) {
                chart.draw_series(std::iter::once(Cross::new(
                    (s.delay_ms, s.mean.min(y_max)),
                    9,
                    color.stroke_width(3),
                )))?;
            }
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    }
    root.present()?;
    Ok(())
}

/// The prediction on a panel: the linear loop's RMS error scaled to the measured L2 at
/// the first delay, dashed; where it predicts the loop unstable, a dotted vertical.
fn draw_prediction<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    stats: &[super::Stat],
    color: RGBColor,
    y_max: f64,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let first = stats.iter().find(|s| s.predicted_rms.is_finite() && s.predicted_rms > 0.0);
    if let Some(f) = first {
        let k = f.mean / f.predicted_rms;
        chart
            .draw_series(DashedLineSeries::new(
                stats
                    .iter()
                    .filter(|s| s.predicted_rms.is_finite())
                    .map(|s| (s.delay_ms, (s.predicted_rms * k).min(y_max))),
                6,
                4,
                color.stroke_width(1),
            ))?
            .label(format!("predicted RMS x {k:.2} (scaled to the measured L2 at {:.1} ms)", f.delay_ms))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(1)));
    }
    if let Some(s) = stats.iter().find(|s| s.predicted && !s.predicted_stable) {
        chart
            .draw_series(DashedLineSeries::new([(s.delay_ms, 0.0), (s.delay_ms, y_max)], 3, 3, color.stroke_width(2)))?
            .label(format!("predicted unstable from {:.1} ms", s.delay_ms))
            .legend(move |(x, y)| PathElement::new(vec![(x + 9, y - 6), (x + 9, y + 6)], color.stroke_width(2)));
    }
    Ok(())
}

/// Draws the sweep's curves into a PNG and an SVG.
pub fn sweep_figure(rows: &[Row], png: &Path, svg: &Path) -> anyhow::Result<()> {
    hil_monitor::png_and_svg!(draw_sweep, SWEEP_SIZE, png, svg, rows)
}

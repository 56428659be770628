//! The sweep's figure (the shared font and colours are the monitor's).

use crate::sweep::{Row, curves};
use hil_monitor::plot::{FAMILY, PALETTE, draw_legend, register_font};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Figure size (px).
const SWEEP_SIZE: (u32, u32) = (1500, 520);
const SOAK_SIZE: (u32, u32) = (1100, 760);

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
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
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

fn draw_soak<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    samples: &[crate::soak::RssSample],
    windows: &[crate::soak::Window],
    total_s: f64,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (top, bottom) = root.split_vertically(SOAK_SIZE.1 * 3 / 5);
    let mut roles: Vec<&str> = samples.iter().map(|s| s.role.as_str()).collect();
    roles.sort();
    roles.dedup();
    let mib = |k: u64| k as f64 / 1024.0;
    let y_max = samples.iter().map(|s| mib(s.rss_kib)).fold(0.0, f64::max).max(1.0) * 1.15;
    let x_max = (total_s / 60.0).max(1e-3);
    let mut chart = ChartBuilder::on(&top)
        .caption("Resident memory of each role over the soak", (FAMILY, 18))
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max * 1.02, 0.0..y_max)?;
    chart
        .configure_mesh()
        .x_desc("time (min)")
        .y_desc("RSS (MiB)")
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 14))
        .draw()?;
    let warm = total_s / 60.0 * crate::soak::WARM_UP_FRACTION;
    chart.draw_series(std::iter::once(PathElement::new(vec![(warm, 0.0), (warm, y_max)], BLACK.mix(0.3))))?;
    for (i, role) in roles.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let pts = samples.iter().filter(|s| s.role == *role).map(|s| (s.t_s / 60.0, mib(s.rss_kib)));
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
            .label(*role)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
    }
    draw_legend(&mut chart, SeriesLabelPosition::LowerRight)?;
    let m_max = windows.iter().map(|w| w.misses as f64).fold(0.0, f64::max).max(1.0) * 1.1;
    let s_max = windows.iter().map(|w| w.steal_s * 1e3).fold(0.0, f64::max).max(1.0) * 1.1;
    let mut lower = ChartBuilder::on(&bottom)
        .caption("Deadline misses and host steal per sampling window", (FAMILY, 16))
        .margin(14)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .right_y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max * 1.02, 0.0..m_max)?
        .set_secondary_coord(0.0..x_max * 1.02, 0.0..s_max);
    lower.configure_mesh().x_desc("time (min)").y_desc("misses").label_style((FAMILY, 13)).draw()?;
    lower.configure_secondary_axes().y_desc("steal (ms)").label_style((FAMILY, 13)).draw()?;
    let red = PALETTE[3];
    lower
        .draw_series(windows.iter().map(|w| {
            let x = w.start_s / 60.0;
            PathElement::new(vec![(x, 0.0), (x, w.misses as f64)], red.stroke_width(3))
        }))?
        .label("deadline misses")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], red.stroke_width(3)));
    let grey = BLACK.mix(0.6);
    lower
        .draw_secondary_series(LineSeries::new(windows.iter().map(|w| (w.start_s / 60.0, w.steal_s * 1e3)), grey))?
        .label("host steal (ms, right axis)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], grey));
    lower
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FAMILY, 13))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

/// Draws the soak's RSS curves (the grey line ends the warm-up) and its deadline misses
/// against host steal per window into a PNG and an SVG.
pub fn soak_figure(
    samples: &[crate::soak::RssSample],
    windows: &[crate::soak::Window],
    total_s: f64,
    png: &Path,
    svg: &Path,
) -> anyhow::Result<()> {
    register_font();
    draw_soak(&BitMapBackend::new(png, SOAK_SIZE).into_drawing_area(), samples, windows, total_s)?;
    draw_soak(&SVGBackend::new(svg, SOAK_SIZE).into_drawing_area(), samples, windows, total_s)?;
    Ok(())
}

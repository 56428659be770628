//! `hilbench run --tui`: the launcher's own Zenoh session watches the bench and draws
//! the monitor's dashboard; q or Ctrl-C asks the plant to stop, so that the trial ends
//! normally and the recording is complete.

use hil_common::keys::BenchKeys;
use hil_common::scenario::Scenario;
use hil_common::session::{NetworkArgs, put, stream_publisher, subscribe};
use hil_common::wire::{Control, ControllerTrace, PlantStatus, RunEvent, decode, encode};
use hil_monitor::collector::Record;
use hil_monitor::dashboard::Dashboard;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Frame period of the dashboard: 20 frames per second.
const FRAME: Duration = Duration::from_millis(50);

/// Runs the dashboard until `finished` is set (every role has exited).
pub fn run(s: &Scenario, bench_id: &str, net: NetworkArgs, finished: Arc<AtomicBool>) -> anyhow::Result<()> {
    let keys = BenchKeys::new(bench_id);
    let session = net.open()?;
    let (tx, rx) = mpsc::channel::<(Instant, Record)>();
    let fwd = |tx: &mpsc::Sender<(Instant, Record)>, f: fn(&[u8]) -> Option<Record>| {
        let tx = tx.clone();
        move |b: &[u8]| {
            if let Some(r) = f(b) {
                let _ = tx.send((Instant::now(), r));
            }
        }
    };
    let _subs = [
        subscribe(&session, keys.status(), fwd(&tx, |b| decode::<PlantStatus>(b).ok().map(Record::Status)))?,
        subscribe(&session, keys.trace(), fwd(&tx, |b| decode::<ControllerTrace>(b).ok().map(Record::Trace)))?,
        subscribe(&session, keys.event(), fwd(&tx, |b| decode::<RunEvent>(b).ok().map(Record::Event)))?,
    ];
    let control = stream_publisher(&session, keys.control())?;
    let mut dash = Dashboard::new(s, bench_id);
    let t0 = Instant::now();
    let mut terminal = ratatui::init();
    let mut stop_sent = false;
    let result = (|| -> anyhow::Result<()> {
        while !finished.load(Ordering::Relaxed) {
            while let Ok((at, r)) = rx.try_recv() {
                dash.on_record(&r, at.duration_since(t0).as_nanos() as u64);
            }
            terminal.draw(|f| dash.render(f))?;
            if event::poll(FRAME)?
                && let Event::Key(k) = event::read()?
                && k.kind == KeyEventKind::Press
            {
                let quit = k.code == KeyCode::Char('q')
                    || (k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL));
                if quit && !stop_sent {
                    put(&control, encode(&Control::Stop))?;
                    stop_sent = true;
                }
            }
        }
        Ok(())
    })();
    ratatui::restore();
    result
}

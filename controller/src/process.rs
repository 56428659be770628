//! The controller process: samples in, commands out, as fast as they come.

use crate::control::AnyController;
use anyhow::Context;
use hil_common::keys::Role;
use hil_common::session::{Presence, RoleArgs, declare_alive, loop_publisher, put, subscribe};
use hil_common::wire::{RunEvent, Sample, decode, encode};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

/// How long the controller waits for the plant to appear.
pub const PLANT_TIMEOUT: Duration = Duration::from_secs(30);

#[derive(Debug, clap::Args)]
pub struct ControllerArgs {
    #[command(flatten)]
    pub role: RoleArgs,
}

/// Runs the controller role until the plant ends the trial.
pub fn run(args: &ControllerArgs) -> anyhow::Result<()> {
    let (s, keys) = args.role.load()?;
    let session = args.role.net.open()?;
    let command = loop_publisher(&session, keys.command())?;
    let trace = loop_publisher(&session, keys.trace())?;
    let rejected = Arc::new(AtomicU32::new(0));
    let (tx, samples) = mpsc::channel::<Sample>();
    let rej = rejected.clone();
    let _sample_sub = subscribe(&session, keys.sample(), move |bytes| {
        match decode::<Sample>(bytes) {
            Ok(s) => {
                let _ = tx.send(s);
            }
            Err(_) => {
                rej.fetch_add(1, Ordering::Relaxed);
            }
        }
    })?;
    let done = Arc::new(AtomicBool::new(false));
    let d = done.clone();
    let _event_sub = subscribe(&session, keys.event(), move |bytes| {
        if let Ok(RunEvent::Done { .. }) = decode::<RunEvent>(bytes) {
            d.store(true, Ordering::Relaxed);
        }
    })?;
    let presence = Presence::watch(&session, &keys)?;
    let _token = declare_alive(&session, &keys, Role::Controller)?;
    presence.wait_all(&[Role::Plant], PLANT_TIMEOUT)?;
    let mut ctl = AnyController::from_scenario(&s);
    loop {
        match samples.recv_timeout(Duration::from_millis(20)) {
            Ok(sample) => {
                let start = Instant::now();
                match ctl.step(&sample) {
                    Ok(mut out) => {
                        put(&command, encode(&out.command))?;
                        out.trace.compute_ns =
                            start.elapsed().as_nanos().min(u128::from(u32::MAX)) as u32;
                        out.trace.rejected = rejected.load(Ordering::Relaxed);
                        put(&trace, encode(&out.trace))?;
                    }
                    Err(_) => {
                        rejected.fetch_add(1, Ordering::Relaxed);
                    }
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if done.load(Ordering::Relaxed) {
                    return Ok(());
                }
                if presence.was_lost(Role::Plant) {
                    anyhow::bail!(
                        "the plant of bench {} is gone (its liveliness token vanished)",
                        keys.id
                    );
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => anyhow::bail!("sample subscriber closed"),
        }
    }
}

/// `controller` binary and `hilbench controller`.
pub fn main_with(args: &ControllerArgs) -> std::process::ExitCode {
    match run(args).context("controller") {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("controller: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

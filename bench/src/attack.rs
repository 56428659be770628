//! `hilbench attack`: a hostile Zenoh session on one bench's keys, to test a set-up's
//! defences. It overhears `hil/<id>/**` and answers each message it hears with a
//! replay, a copy with one bit flipped, a truncated copy, a copy on another of the
//! bench's keys, and random bytes (up to past the decoders' size limit). With
//! `--forge` it also publishes well-formed forgeries with valid checksums: full-scale
//! and NaN torques for the ticks it hears, future samples, statuses and traces, stop
//! requests and end events.
//!
//! Garbage, replays and flipped copies are what a bench must shrug off in any profile;
//! forgeries only the secure profile keeps out (the wire checksum is not a signature).

use hil_common::impair::mix;
use hil_common::joints::Joints;
use hil_common::keys::BenchKeys;
use hil_common::session::NetworkArgs;
use hil_common::wire::{
    Command, Control, ControllerTrace, EndReason, MAX_PAYLOAD_BYTES, PlantCounters, PlantStatus, RunEvent, Sample,
    decode, encode,
};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::qos::CongestionControl;
use zenoh::sample::Locality;

/// Largest torque the forgeries carry (N m): the shoulder motor's limit, Table 1.
const FORGED_TORQUE_NM: f64 = 200.0;
/// Every how many overheard messages a forged stop request and end event go out.
const FORGED_CONTROL_EVERY: u64 = 50;

#[derive(Debug, clap::Args)]
pub struct AttackArgs {
    /// The bench to attack: its keys are under hil/<ID>/.
    #[arg(long, value_name = "ID")]
    pub bench_id: String,
    #[command(flatten)]
    pub net: NetworkArgs,
    /// Also publish well-formed forgeries (valid checksums) of every message type.
    #[arg(long)]
    pub forge: bool,
    /// Give up after this many seconds (the attack also ends with the bench's end event).
    #[arg(long, default_value_t = 60.0, value_parser = hil_common::time::parse_seconds)]
    pub seconds: f64,
    /// Seed of the random bytes, bit positions and forged values.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// What the attacker heard and sent.
#[derive(Debug, Default, Clone, serde::Serialize)]
pub struct AttackReport {
    /// Messages overheard on the bench's keys (from other sessions).
    pub overheard: u64,
    /// Of those, samples (the loop was running while the attacker listened).
    pub overheard_samples: u64,
    pub replays: u64,
    pub bit_flips: u64,
    pub truncated: u64,
    pub wrong_key: u64,
    pub garbage: u64,
    pub forged: u64,
    /// The bench's end event was overheard.
    pub saw_end: bool,
}

/// Counter-based random numbers (SplitMix64).
struct Rng {
    seed: u64,
    n: u64,
}

impl Rng {
    fn next(&mut self) -> u64 {
        self.n += 1;
        mix(self.seed ^ mix(self.n))
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    fn signed_unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Attacks the bench until its end event, or `seconds`.
pub fn attack(args: &AttackArgs) -> anyhow::Result<AttackReport> {
    let bad = |m: String| -> anyhow::Error { hil_common::exit::BadInput(m).into() };
    hil_common::keys::check_bench_id(&args.bench_id).map_err(|e| bad(format!("--bench-id: {e}")))?;
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        return Err(bad(format!("--seconds: must be > 0, got {}", args.seconds)));
    }
    let keys = BenchKeys::new(&args.bench_id);
    let session = args.net.open()?;
    let (tx, rx) = mpsc::channel::<(String, Vec<u8>)>();
    // our own puts are local: never hear them back (that would feed on itself)
    let _sub = session
        .declare_subscriber(format!("hil/{}/**", args.bench_id))
        .allowed_origin(Locality::Remote)
        .callback(move |s| {
            let _ = tx.send((s.key_expr().as_str().to_owned(), s.payload().to_bytes().into_owned()));
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let leaves = [keys.sample(), keys.command(), keys.status(), keys.trace(), keys.event(), keys.control()];
    let put = |key: &str, bytes: Vec<u8>| {
        let _ = session.put(key, bytes).congestion_control(CongestionControl::Drop).wait();
    };
    let mut rng = Rng { seed: args.seed, n: 0 };
    let mut r = AttackReport::default();
    let end = Instant::now() + Duration::from_secs_f64(args.seconds);
    while Instant::now() < end && !r.saw_end {
        let Ok((key, bytes)) = rx.recv_timeout(Duration::from_millis(20)) else { continue };
        r.overheard += 1;
        if key == keys.sample() {
            r.overheard_samples += 1;
        }
        if key == keys.event() && matches!(decode::<RunEvent>(&bytes), Ok(RunEvent::Done { .. })) {
            r.saw_end = true;
        }
        put(&key, bytes.clone());
        r.replays += 1;
        if !bytes.is_empty() {
            let mut flipped = bytes.clone();
            let bit = rng.below(bytes.len() * 8);
            flipped[bit / 8] ^= 1 << (bit % 8);
            put(&key, flipped);
            r.bit_flips += 1;
            put(&key, bytes[..bytes.len() - 1].to_vec());
            r.truncated += 1;
        }
        let other = &leaves[rng.below(leaves.len())];
        if *other != key {
            put(other, bytes.clone());
            r.wrong_key += 1;
        }
        let garbage: Vec<u8> = (0..rng.below(MAX_PAYLOAD_BYTES + 64)).map(|_| rng.next() as u8).collect();
        put(&leaves[rng.below(leaves.len())], garbage);
        r.garbage += 1;
        if args.forge {
            r.forged += forge(&keys, &key, &bytes, r.overheard, &mut rng, &put);
        }
    }
    Ok(r)
}

/// Well-formed forgeries prompted by one overheard message; returns how many went out.
fn forge(keys: &BenchKeys, key: &str, bytes: &[u8], n: u64, rng: &mut Rng, put: &impl Fn(&str, Vec<u8>)) -> u64 {
    let mut sent = 0;
    let mut send = |k: String, b: Vec<u8>| {
        put(&k, b);
        sent += 1;
    };
    if key == keys.sample()
        && let Ok(s) = decode::<Sample>(bytes)
    {
        // forged with the bench's joint count (the sample's): frames a receiver decodes
        let n = s.joints();
        let splat = |x: f64| Joints::splat(n, x).unwrap_or_default();
        let tau = Joints::try_from_fn(n, |_| FORGED_TORQUE_NM * rng.signed_unit()).unwrap_or_default();
        send(keys.command(), encode(&Command { seq: s.seq, tick: s.tick, tau_nm: tau }));
        send(keys.command(), encode(&Command { seq: s.seq, tick: s.tick, tau_nm: splat(f64::NAN) }));
        let counts = Joints::try_from_fn(n, |_| rng.next() as i32).unwrap_or_default();
        send(keys.sample(), encode(&Sample { seq: s.seq + 1, tick: s.tick + 1, counts, exact: None }));
        let status = PlantStatus {
            tick: s.tick + 1,
            q_rad: splat(0.0),
            dq_rad_s: splat(FORGED_TORQUE_NM),
            tau_applied_nm: splat(0.0),
            flags: 0,
            saturated: 0,
            lateness_ns: 0,
            rtt_ns: 0,
            injected_ns: 0,
            command_tick: s.tick,
            last_effect_tick: s.tick,
        };
        send(keys.status(), encode(&status));
        let trace = ControllerTrace {
            tick: s.tick + 1,
            dq_measured_rad_s: splat(0.0),
            qd_dot_rad_s: splat(0.0),
            error_rad_s: splat(FORGED_TORQUE_NM),
            z_rad: splat(0.0),
            tau_nm: splat(0.0),
            compute_ns: 0,
            rejected: 0,
        };
        send(keys.trace(), encode(&trace));
    }
    if n.is_multiple_of(FORGED_CONTROL_EVERY) {
        send(keys.control(), encode(&Control::Stop));
        let done = RunEvent::Done {
            last_tick: 1,
            complete: false,
            reason: EndReason::Stopped,
            counters: PlantCounters::default(),
        };
        send(keys.event(), encode(&done));
    }
    sent
}

//! The loop's links in virtual time: where each sample and command goes, and when.
//!
//! Used by the in-process trial and by the lockstep plant, so that both deliver the same
//! messages at the same virtual times. The plant owns virtual time, so it plays the
//! network: it hands samples to the controller in order of their delivery time and
//! gives each command its arrival time.

use hil_common::impair::{LinkId, LinkModel, LinkSpec};
use hil_common::joints::Joints;
use hil_common::scenario::{Scenario, ScenarioError};
use hil_common::time::Nanos;
use hil_common::wire::LinkCounts;
use hil_common::wire::Sample;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

/// The impairment models of the sensor link, the command link and the compute time.
#[derive(Debug, Clone)]
pub struct Impairments {
    sensor: LinkModel,
    command: LinkModel,
    compute: LinkModel,
    /// K h + c: the scenario's fixed command latency.
    fixed_ns: Nanos,
}

impl Impairments {
    pub fn from_scenario(s: &Scenario) -> Result<Self, ScenarioError> {
        let spec = |field: &str, l: &hil_common::scenario::LinkSection| -> Result<LinkSpec, ScenarioError> {
            l.spec().map_err(|e| ScenarioError::Invalid { field: field.into(), message: e.to_string() })
        };
        Ok(Impairments {
            sensor: LinkModel::new(spec("link.sensor.netem", &s.link.sensor)?, s.seed, LinkId::Sensor),
            command: LinkModel::new(spec("link.command.netem", &s.link.command)?, s.seed, LinkId::Command),
            compute: LinkModel::new(spec("link.compute.netem", &s.link.compute)?, s.seed, LinkId::Compute),
            fixed_ns: s.timing.command_latency_ns(),
        })
    }

    /// Delivery times of sample `tick` sent at `sent_ns`: none (lost), one, or two (duplicated).
    pub fn sample_deliveries(&mut self, tick: u32, sent_ns: Nanos) -> Vec<Nanos> {
        let f = self.sensor.fate(tick);
        f.delay_ns.into_iter().chain(f.copy_delay_ns).map(|d| sent_ns + d).collect()
    }

    /// Puts sample `sample`, taken at `sent_ns`, on the sensor link; counts a loss or a
    /// duplicate. Returns the delay of its first delivery (None: lost).
    pub fn send(
        &mut self,
        queue: &mut SensorQueue,
        (sample, effort): (Sample, Option<Joints<f64>>),
        sent_ns: Nanos,
        links: &mut LinkCounts,
    ) -> Option<Nanos> {
        let deliveries = self.sample_deliveries(sample.tick, sent_ns);
        LinkCounts::count(&mut links.samples_lost, &mut links.samples_duplicated, deliveries.len());
        queue.push(sample, effort, &deliveries);
        deliveries.first().map(|d| d - sent_ns)
    }

    /// The controller's compute time for the sample of `tick` (fixed part plus drawn part).
    pub fn compute_ns(&mut self, tick: u32) -> Nanos {
        self.fixed_ns + self.compute.fate(tick).delay_ns.unwrap_or(0)
    }

    /// The extra latency a real-time plant adds to a command's real arrival: the fixed
    /// part, the drawn compute time and the command link's delay (None: lost).
    pub fn injected_command_ns(&mut self, tick: u32) -> Vec<Nanos> {
        let c = self.compute_ns(tick);
        let f = self.command.fate(tick);
        f.delay_ns.into_iter().chain(f.copy_delay_ns).map(|d| c + d).collect()
    }

    /// Arrival times at the plant of the command answering the sample of `tick`,
    /// delivered to the controller at `delivered_ns` (empty: lost).
    pub fn command_arrivals(&mut self, tick: u32, delivered_ns: Nanos) -> Vec<Nanos> {
        self.injected_command_ns(tick).into_iter().map(|d| delivered_ns + d).collect()
    }

    /// No sample is delivered sooner than this after it is sent.
    pub fn sensor_min_delay_ns(&self) -> Nanos {
        self.sensor.spec().min_delay_ns()
    }
}

/// A sample on its way to the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InFlight {
    pub at_ns: Nanos,
    pub sample: Sample,
    /// The torque in force at the sample's tick, when the board keeps it (a ROS 2 trial).
    pub effort: Option<Joints<f64>>,
    /// Newer than every sample delivered before it: the controller will use it (a stale
    /// one, overtaken or duplicated, it discards and does not answer).
    pub fresh: bool,
}

/// Samples in flight on the sensor link, delivered in order of their delivery time
/// (ties: in tick order).
#[derive(Debug, Clone, Default)]
pub struct SensorQueue {
    heap: BinaryHeap<Reverse<(Nanos, u32, u8)>>,
    samples: HashMap<u32, (Sample, Option<Joints<f64>>, u8)>,
    newest_delivered: Option<u32>,
}

impl SensorQueue {
    pub fn push(&mut self, sample: Sample, effort: Option<Joints<f64>>, deliveries: &[Nanos]) {
        if deliveries.is_empty() {
            return;
        }
        for (copy, at) in deliveries.iter().enumerate() {
            self.heap.push(Reverse((*at, sample.tick, copy as u8)));
        }
        self.samples.insert(sample.tick, (sample, effort, deliveries.len() as u8));
    }

    /// The next delivery due strictly before `before_ns` (or any, with `None`).
    pub fn pop_due(&mut self, before_ns: Option<Nanos>) -> Option<InFlight> {
        let Reverse((at, tick, _)) = *self.heap.peek()?;
        if before_ns.is_some_and(|b| at >= b) {
            return None;
        }
        self.heap.pop();
        let entry = self.samples.get_mut(&tick)?;
        let (sample, effort) = (entry.0, entry.1);
        entry.2 -= 1;
        if entry.2 == 0 {
            self.samples.remove(&tick);
        }
        let fresh = self.newest_delivered.is_none_or(|n| tick > n);
        if fresh {
            self.newest_delivered = Some(tick);
        }
        Some(InFlight { at_ns: at, sample, effort, fresh })
    }

    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(tick: u32) -> Sample {
        Sample { seq: tick, tick, counts: [0, 0].into(), exact: None }
    }

    #[test]
    fn delivers_in_time_order_and_marks_overtaken_samples_stale() {
        let mut q = SensorQueue::default();
        q.push(sample(0), None, &[5_000_000]);
        q.push(sample(1), None, &[3_000_000, 9_000_000]);
        q.push(sample(2), None, &[]);
        assert!(q.pop_due(Some(3_000_000)).is_none());
        let a = q.pop_due(Some(10_000_000)).unwrap();
        assert_eq!((a.sample.tick, a.fresh), (1, true));
        let b = q.pop_due(Some(10_000_000)).unwrap();
        assert_eq!((b.sample.tick, b.fresh), (0, false));
        let c = q.pop_due(None).unwrap();
        assert_eq!((c.sample.tick, c.fresh, c.at_ns), (1, false, 9_000_000));
        assert!(q.is_empty());
    }
}

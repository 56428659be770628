//! Key expressions of one bench: everything lives under `hil/<bench-id>/`, so several
//! benches share one Zenoh network without cross-talk.

/// Prefix of every key of the project.
pub const ROOT: &str = "hil";

/// The three roles of a bench; each declares a liveliness token
/// `hil/<id>/alive/<role>/<instance>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    Plant,
    Controller,
    Monitor,
}

impl Role {
    pub const ALL: [Role; 3] = [Role::Plant, Role::Controller, Role::Monitor];

    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
            Role::Monitor => "monitor",
        }
    }

    pub fn from_name(s: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.name() == s)
    }
}

/// The keys of bench `id`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BenchKeys {
    pub id: String,
}

/// Bench ids are one key chunk: letters, digits, '-' and '_'.
pub fn valid_bench_id(id: &str) -> bool {
    !id.is_empty() && id.len() <= 64 && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
}

/// [`valid_bench_id`], with the message every command gives for a bad one.
pub fn check_bench_id(id: &str) -> Result<(), String> {
    if valid_bench_id(id) { Ok(()) } else { Err(format!("must be 1-64 of [A-Za-z0-9_-], got `{id}`")) }
}

impl BenchKeys {
    pub fn new(id: &str) -> Self {
        BenchKeys { id: id.to_owned() }
    }

    fn key(&self, leaf: &str) -> String {
        format!("{ROOT}/{}/{leaf}", self.id)
    }

    /// [`crate::wire::Sample`], plant -> controller.
    pub fn sample(&self) -> String {
        self.key("sample")
    }

    /// [`crate::wire::Command`], controller -> plant.
    pub fn command(&self) -> String {
        self.key("command")
    }

    /// [`crate::wire::Effort`], plant -> the ROS 2 link, one per sample (a `[ros2]` trial).
    pub fn effort(&self) -> String {
        self.key("effort")
    }

    /// [`crate::wire::PlantStatus`], plant -> monitor, one per tick.
    pub fn status(&self) -> String {
        self.key("status")
    }

    /// [`crate::wire::BoardInput`], plant -> monitor: what the board was given (the
    /// run's timing, for `hilbench rerun`).
    pub fn input(&self) -> String {
        self.key("input")
    }

    /// [`crate::wire::ControllerTrace`], controller -> monitor, one per sample used.
    pub fn trace(&self) -> String {
        self.key("trace")
    }

    /// [`crate::wire::RunEvent`], plant -> all: start and end of the trial.
    pub fn event(&self) -> String {
        self.key("event")
    }

    /// [`crate::wire::Control`] to the plant (e.g. stop the trial from the dashboard).
    pub fn control(&self) -> String {
        self.key("control")
    }

    /// Live metrics of the monitor, postcard (see the README for the field order).
    pub fn metrics(&self) -> String {
        self.key("metrics")
    }

    /// The same live metrics as JSON, for clients in other languages.
    pub fn metrics_json(&self) -> String {
        self.key("metrics/json")
    }

    /// The run's summary as JSON (monitor -> anyone), once, at the end of the trial.
    pub fn summary(&self) -> String {
        self.key("summary")
    }

    /// Liveliness token of one instance of a role: `hil/<id>/alive/<role>/<instance>`.
    pub fn alive(&self, role: Role, instance: &str) -> String {
        self.key(&format!("alive/{}/{instance}", role.name()))
    }

    /// All liveliness tokens of this bench (with or without an instance chunk).
    pub fn alive_all(&self) -> String {
        self.key("alive/**")
    }

    /// The role and instance named by a liveliness key of this bench. A token without
    /// an instance chunk (`alive/plant`) is an instance too, named "": whatever declares
    /// it claims the role.
    pub fn role_of(&self, key: &str) -> Option<(Role, String)> {
        let rest = key.strip_prefix(&self.key("alive/"))?;
        let (role, instance) = rest.split_once('/').unwrap_or((rest, ""));
        Some((Role::from_name(role)?, instance.to_owned()))
    }

    /// Liveliness token a plant holds from its start to tick 0 (waiting for the other
    /// roles, or for a start request with `--wait-start`): the other roles wait for the
    /// start as long as it is present.
    pub fn starting(&self) -> String {
        self.key("starting")
    }
}

/// A name for this process's instance of a role, unique on the bench: pid and time, and
/// the digest of the scenario it runs (`-s` and 16 hex digits, [`digest_of_instance`]).
pub fn instance_id(scenario_digest: &str) -> String {
    let t = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0);
    format!("p{}-{}-s{scenario_digest}", std::process::id(), t % 1_000_000_000_000)
}

/// The scenario digest an instance name carries (`...-s` and 16 hex digits), if any: a
/// token of another client (an SDK controller's, a bare `alive/controller`) carries none.
pub fn digest_of_instance(instance: &str) -> Option<&str> {
    let (_, d) = instance.rsplit_once("-s")?;
    (d.len() == 16 && d.bytes().all(|b| b.is_ascii_hexdigit())).then_some(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_instance_names_its_scenario_digest() {
        let i = instance_id("0123456789abcdef");
        assert_eq!(digest_of_instance(&i), Some("0123456789abcdef"));
        for other in ["", "p1-2", "p1-2-s0123", "p1-2-s0123456789abcdeg", "sdk-python"] {
            assert_eq!(digest_of_instance(other), None, "{other}");
        }
    }

    #[test]
    fn keys_are_scoped_by_bench_id() {
        let a = BenchKeys::new("a");
        assert_eq!(a.sample(), "hil/a/sample");
        assert_eq!(a.role_of("hil/a/alive/controller/p1-2"), Some((Role::Controller, "p1-2".into())));
        assert_eq!(a.role_of("hil/a/alive/controller"), Some((Role::Controller, String::new())));
        assert_eq!(a.role_of("hil/b/alive/controller/x"), None);
        assert_eq!(a.role_of("hil/a/alive/pilot/x"), None);
        assert_eq!(a.role_of(&a.alive(Role::Plant, "i")), Some((Role::Plant, "i".into())));
        assert!(valid_bench_id("run-42_x") && !valid_bench_id("a/b") && !valid_bench_id("*"));
    }
}

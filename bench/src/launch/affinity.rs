//! Where each role's process runs (`--affinity`): CPU sets chosen by the launcher and
//! applied to a role from its first instruction, so that every thread it starts
//! (Zenoh's runtime included) inherits them.
//!
//! Measured in BENCHMARKS.md ("Affinity per role"): on a 2-core machine a wake-up
//! across cores costs more than the whole socket round trip, so the loop's two
//! processes share one core and the monitor (file writes, compression, figures) gets
//! the other.

use super::ROLES;

/// The most CPUs a set names (a bit each).
pub const MAX_CPU: usize = 63;

/// A set of CPUs, one bit each.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CpuSet(pub u64);

impl CpuSet {
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    pub fn cpus(self) -> impl Iterator<Item = usize> {
        (0..=MAX_CPU).filter(move |c| self.0 & (1 << c) != 0)
    }

    /// `0`, `0-3`, `0,2`: the kernel's cpu-list format.
    pub fn parse(s: &str) -> Result<CpuSet, String> {
        let mut set = 0u64;
        for part in s.split(',') {
            let num = |x: &str| -> Result<usize, String> {
                let c: usize = x.trim().parse().map_err(|_| format!("`{x}` is not a CPU number"))?;
                if c > MAX_CPU {
                    return Err(format!("CPU {c} is above {MAX_CPU}"));
                }
                Ok(c)
            };
            let (a, b) = match part.split_once('-') {
                Some((a, b)) => (num(a)?, num(b)?),
                None => (num(part)?, num(part)?),
            };
            if a > b {
                return Err(format!("`{part}`: the range runs backwards"));
            }
            (a..=b).for_each(|c| set |= 1 << c);
        }
        Ok(CpuSet(set))
    }

    /// The CPUs this process may run on.
    pub fn allowed() -> CpuSet {
        // SAFETY: sched_getaffinity fills the zeroed set we own; on failure it is unused.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
                return CpuSet(0);
            }
            CpuSet((0..=MAX_CPU).filter(|&c| libc::CPU_ISSET(c, &set)).fold(0, |m, c| m | 1 << c))
        }
    }

    /// Confines the calling thread, and every thread it starts from now on, to the set.
    pub fn pin_this_thread(self) -> std::io::Result<()> {
        let set = self.to_libc();
        // SAFETY: sched_setaffinity reads the set we own, for the calling thread (0).
        if unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) } == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }

    /// The set as the kernel's type, for sched_setaffinity.
    pub fn to_libc(self) -> libc::cpu_set_t {
        // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET stays within it (<= 63).
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            self.cpus().for_each(|c| libc::CPU_SET(c, &mut set));
            set
        }
    }
}

impl std::fmt::Display for CpuSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let cpus: Vec<String> = self.cpus().map(|c| c.to_string()).collect();
        write!(f, "{}", cpus.join(","))
    }
}

/// `--affinity`: `auto` (the default), `off`, or `ROLE=CPUS,...` (`plant=1,controller=1,monitor=0`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Affinity {
    /// Where at least two CPUs are allowed: plant and controller on the last one, the
    /// monitor on the others; on one CPU, nothing is set.
    #[default]
    Auto,
    /// The scheduler decides (no set is applied).
    Off,
    /// A set per role, in [`ROLES`]' order (an empty set: not pinned).
    Explicit([CpuSet; 3]),
}

impl Affinity {
    pub fn parse(s: &str) -> Result<Affinity, String> {
        match s {
            "auto" => return Ok(Affinity::Auto),
            "off" => return Ok(Affinity::Off),
            _ => {}
        }
        let mut sets = [CpuSet::default(); 3];
        // `plant=1,controller=0-1`: a comma starts a new role only before `name=`
        let mut role: Option<usize> = None;
        let mut text = [String::new(), String::new(), String::new()];
        for part in s.split(',') {
            if let Some((name, cpus)) = part.split_once('=') {
                let i = ROLES
                    .iter()
                    .position(|r| *r == name.trim())
                    .ok_or_else(|| format!("`{name}` is not a role (one of {}; or `auto`, `off`)", ROLES.join(", ")))?;
                if !text[i].is_empty() {
                    return Err(format!("`{name}` is given twice"));
                }
                text[i] = cpus.to_owned();
                role = Some(i);
            } else {
                let i = role.ok_or_else(|| format!("`{s}`: expected auto, off or ROLE=CPUS,..."))?;
                text[i] = format!("{},{part}", text[i]);
            }
        }
        for (i, t) in text.iter().enumerate() {
            if !t.is_empty() {
                sets[i] = CpuSet::parse(t).map_err(|e| format!("{}: {e}", ROLES[i]))?;
            }
        }
        Ok(Affinity::Explicit(sets))
    }

    /// The set of each role (in [`ROLES`]' order) given the CPUs this process may use;
    /// an empty set leaves the role to the scheduler.
    pub fn sets(self, allowed: CpuSet) -> [CpuSet; 3] {
        match self {
            Affinity::Off => [CpuSet::default(); 3],
            Affinity::Explicit(s) => s,
            Affinity::Auto => Affinity::spread(0, allowed).sets(allowed),
        }
    }

    /// A set naming a CPU this process may not use is refused (the kernel would refuse
    /// it at the role's start, and the role would run anywhere).
    pub fn check(self, allowed: CpuSet) -> Result<(), String> {
        let Affinity::Explicit(sets) = self else { return Ok(()) };
        for (role, set) in ROLES.iter().zip(sets) {
            let outside = CpuSet(set.0 & !allowed.0);
            if !outside.is_empty() {
                return Err(format!(
                    "{role}={set}: CPU {outside} is not one this process may use (allowed: {allowed})"
                ));
            }
        }
        Ok(())
    }

    /// `auto` for the `slot`-th of several benches run side by side (a sweep's jobs):
    /// each one's loop on its own CPU, counting down from the last, its monitor on the
    /// others.
    pub fn spread(slot: usize, allowed: CpuSet) -> Affinity {
        let cpus: Vec<usize> = allowed.cpus().collect();
        if cpus.len() < 2 {
            return Affinity::Off;
        }
        let loop_cpu = cpus[cpus.len() - 1 - slot % cpus.len()];
        let loop_set = CpuSet(1 << loop_cpu);
        let others = CpuSet(allowed.0 & !loop_set.0);
        Affinity::Explicit([loop_set, loop_set, others])
    }
}

impl std::fmt::Display for Affinity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Affinity::Auto => write!(f, "auto"),
            Affinity::Off => write!(f, "off"),
            Affinity::Explicit(sets) => {
                let parts: Vec<String> =
                    ROLES.iter().zip(sets).filter(|(_, s)| !s.is_empty()).map(|(r, s)| format!("{r}={s}")).collect();
                write!(f, "{}", parts.join(","))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_lists_parse_as_the_kernel_writes_them() {
        assert_eq!(CpuSet::parse("0").unwrap(), CpuSet(1));
        assert_eq!(CpuSet::parse("0-2,5").unwrap(), CpuSet(0b100111));
        assert!(CpuSet::parse("3-1").unwrap_err().contains("backwards"));
        assert!(CpuSet::parse("64").unwrap_err().contains("above"));
        assert!(CpuSet::parse("x").unwrap_err().contains("not a CPU"));
    }

    #[test]
    fn roles_get_their_sets_and_bad_specs_are_named() {
        let a = Affinity::parse("plant=1,controller=0-1,monitor=0").unwrap();
        assert_eq!(a, Affinity::Explicit([CpuSet(2), CpuSet(3), CpuSet(1)]));
        assert_eq!(a.to_string(), "plant=1,controller=0,1,monitor=0");
        assert_eq!(Affinity::parse(&a.to_string()).unwrap(), a);
        assert!(Affinity::parse("robot=1").unwrap_err().contains("not a role"));
        assert!(Affinity::parse("plant=1,plant=2").unwrap_err().contains("twice"));
        assert!(Affinity::parse("1,2").unwrap_err().contains("expected"));
        assert_eq!(Affinity::parse("off").unwrap().sets(CpuSet(3)), [CpuSet(0); 3]);
        let e = Affinity::parse("plant=1,monitor=0,5").unwrap().check(CpuSet(0b11)).unwrap_err();
        assert!(e.contains("monitor=0,5: CPU 5 is not one this process may use (allowed: 0,1)"), "{e}");
        assert!(a.check(CpuSet(0b11)).is_ok() && Affinity::Auto.check(CpuSet(0)).is_ok());
    }

    #[test]
    fn auto_puts_the_loop_on_the_last_cpu_and_the_monitor_elsewhere() {
        assert_eq!(Affinity::Auto.sets(CpuSet(0b11)), [CpuSet(2), CpuSet(2), CpuSet(1)]);
        assert_eq!(Affinity::Auto.sets(CpuSet(0b1110)), [CpuSet(8), CpuSet(8), CpuSet(6)]);
        assert_eq!(Affinity::Auto.sets(CpuSet(0b100)), [CpuSet(0); 3], "one CPU: nothing to choose");
    }

    #[test]
    fn benches_side_by_side_get_a_cpu_each_for_their_loops() {
        let all = CpuSet(0b11);
        assert_eq!(Affinity::spread(0, all).sets(all), [CpuSet(2), CpuSet(2), CpuSet(1)]);
        assert_eq!(Affinity::spread(1, all).sets(all), [CpuSet(1), CpuSet(1), CpuSet(2)]);
        assert_eq!(Affinity::spread(2, all), Affinity::spread(0, all));
    }
}

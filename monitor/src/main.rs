//! The monitor role of a bench, on its own (also `hilbench monitor`).

#[derive(clap::Parser)]
#[command(name = "monitor", version, about = "hilbench monitor role")]
struct Cli {
    #[command(flatten)]
    args: hil_monitor::process::MonitorArgs,
}

fn main() -> std::process::ExitCode {
    hil_monitor::process::main_with(&<Cli as clap::Parser>::parse().args)
}

//! The controller role of a bench, on its own (also `hilbench controller`).

#[derive(clap::Parser)]
#[command(name = "controller", version, about = "hilbench controller role")]
struct Cli {
    #[command(flatten)]
    args: hil_controller::process::ControllerArgs,
}

fn main() -> std::process::ExitCode {
    hil_controller::process::main_with(&<Cli as clap::Parser>::parse().args)
}

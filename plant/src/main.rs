//! The plant role of a bench, on its own (also `hilbench plant`).

#[derive(clap::Parser)]
#[command(name = "plant", version, about = "hilbench plant role")]
struct Cli {
    #[command(flatten)]
    args: hil_plant::process::PlantArgs,
}

fn main() -> std::process::ExitCode {
    hil_plant::process::main_with(&<Cli as clap::Parser>::parse().args)
}

fn main() -> std::process::ExitCode {
    hilbench::cli::main()
}

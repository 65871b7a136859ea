//! `phonotaxis`: the daemon and its tools. All logic is in the library; see
//! `cli` for the subcommands.

fn main() -> std::process::ExitCode {
    phonotaxis::cli::main()
}

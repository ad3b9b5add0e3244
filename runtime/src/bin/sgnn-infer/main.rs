//! `sgnn-infer`: the portable SG-NN binary — fuse RGB-D scans into sparse TSDFs, mesh them,
//! inspect files, and run the built-in demo.

mod args;
mod complete;
mod demo;
mod fuse;
mod info;
mod mesh;
mod render;
mod report;
mod view;

use std::process::ExitCode;

use clap::Parser;

use args::{Cli, Command};

fn main() -> ExitCode {
    // Like other Unix tools: a closed pipe (`sgnn-infer info … | head`) ends the process quietly
    // instead of panicking in println!.
    #[cfg(target_os = "linux")]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", sgnn_runtime::error_chain(err.as_ref()));
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new().num_threads(n.max(1)).build_global()?;
    }
    match cli.command {
        Command::Fuse(a) => fuse::run(a, cli.quiet),
        Command::Mesh(a) => mesh::run(a, cli.quiet),
        Command::Info(a) => info::run(a),
        Command::Demo(a) => demo::run(a, cli.quiet),
        Command::Complete(a) => complete::run(a, cli.quiet),
        Command::Render(a) => render::run(a, cli.quiet),
        Command::View(a) => view::run(a, cli.quiet),
    }
}

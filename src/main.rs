//! The `playtable` command line; each subcommand lives in its own file under `src/cli/`.

// The command line owns stdout and stderr.
#![allow(clippy::print_stdout, clippy::print_stderr)]

mod cli;

use clap::Parser;

fn main() {
    let mut runtime = RuntimeDir::create();
    rasterize_in_the_calling_thread();
    // A panic inside rapier's step is caught by the world and reported as unstable physics,
    // naming the step; its default panic message would only be noise on stderr.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if !playtable::sim::in_physics_step() {
            default_hook(info);
        }
    }));
    // Everything the command made (worlds, renderers and their GPU devices, worker threads)
    // is dropped or joined inside `run`, before the process exits.
    let cli = match cli::Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            runtime.remove();
            e.exit()
        }
    };
    let result = cli.run();
    // `process::exit` runs no destructors: remove the private runtime folder first.
    runtime.remove();
    if let Err(e) = result {
        if let Some(cli::Exit(code, message)) = e.downcast_ref::<cli::Exit>() {
            eprintln!("{message}");
            std::process::exit(*code);
        }
        eprintln!("error: {}", causes(&e));
        std::process::exit(1);
    }
}

/// Mesa's software rasterizers split each frame over worker threads of their own, one per
/// core. playtable's frames are small (the two CALVIN cameras: 47k pixels) and its workers
/// already fill the cores, so the hand-offs cost more than the split wins: rasterizing in the
/// thread that renders (`LP_NUM_THREADS=0`) made the 60-chain evaluation with both cameras on
/// 2 cores 7.6% faster (717-757 vs 636-704 steps/s, four runs each, alternating), and a
/// single worker no slower. A value the user set is kept.
fn rasterize_in_the_calling_thread() {
    if std::env::var_os("LP_NUM_THREADS").is_none() {
        // Single-threaded here, before anything reads the environment.
        std::env::set_var("LP_NUM_THREADS", "0");
    }
}

/// lavapipe prints warnings at every start without a runtime folder (`XDG_RUNTIME_DIR`): a
/// private one for this process when the environment has none, removed when the command
/// ends, so that a run leaves nothing behind outside the output it was asked to write.
struct RuntimeDir(Option<std::path::PathBuf>);

impl RuntimeDir {
    fn create() -> RuntimeDir {
        if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
            return RuntimeDir(None);
        }
        let dir = std::env::temp_dir().join(format!("playtable-runtime-{}", std::process::id()));
        if std::fs::create_dir_all(&dir).is_err() {
            return RuntimeDir(None);
        }
        // Single-threaded here, before anything reads the environment.
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
        RuntimeDir(Some(dir))
    }

    fn remove(&mut self) {
        if let Some(dir) = self.0.take() {
            // Best effort: a folder that cannot be removed is no reason to fail the command.
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

impl Drop for RuntimeDir {
    fn drop(&mut self) {
        self.remove();
    }
}

/// The error and its causes joined by ": ", leaving out a cause whose text an outer message
/// already holds (several errors name their source in their own message).
fn causes(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

//! The claydem command line: `run` a job spec, `serve` the HTTP service, `predict`, `sweep`,
//! `bench`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

use clap::{Parser, Subcommand};

use claydem::dem::{self, JobSpec, Model};

#[derive(Parser)]
#[command(
    name = "claydem",
    version,
    about = "DEM oedometer simulation of montmorillonite/kaolinite clays"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one job spec (JSON file, or - for stdin) and print the result JSON on stdout.
    Run {
        spec: PathBuf,
        /// Override the spec's model.
        #[arg(long, value_enum)]
        model: Option<ModelArg>,
        /// No progress bar on stderr.
        #[arg(long)]
        quiet: bool,
    },
    /// Serve the HTTP API and the status page (see api/openapi.yaml).
    Serve(claydem::service::ServeArgs),
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ModelArg {
    Theory,
    Dem,
}

fn read_spec(path: &PathBuf) -> Result<JobSpec, String> {
    let text = if path.as_os_str() == "-" {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut std::io::stdin(), &mut s).map_err(|e| e.to_string())?;
        s
    } else {
        std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?
    };
    JobSpec::parse(&text).map_err(|e| format!("invalid spec: {e}"))
}

fn run(spec: PathBuf, model: Option<ModelArg>, quiet: bool) -> Result<(), String> {
    let mut spec = read_spec(&spec)?;
    if let Some(m) = model {
        spec.model = match m {
            ModelArg::Theory => Model::Theory,
            ModelArg::Dem => Model::Dem,
        };
    }
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {percent:>3}% {msg}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        b
    };
    let cancel = AtomicBool::new(false);
    let mut on_progress = |p: &dem::Progress| {
        bar.set_position((p.fraction * 1000.0) as u64);
        bar.set_message(format!(
            "stage {}/{} step {} e={:.4} ratio={:.1e}",
            p.stage + 1,
            p.stages,
            p.step,
            p.void_ratio,
            p.unbalanced_ratio
        ));
    };
    let result = dem::run(&spec, &mut on_progress, &cancel).map_err(|e| e.to_string())?;
    bar.finish_and_clear();
    println!(
        "{}",
        serde_json::to_string_pretty(&result).map_err(|e| e.to_string())?
    );
    Ok(())
}

/// Log to stderr: `RUST_LOG` filters (default `info`), `CLAYDEM_LOG=json` for JSON lines.
fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_writer(std::io::stderr);
    if std::env::var("CLAYDEM_LOG").is_ok_and(|v| v == "json") {
        builder.json().init();
    } else {
        builder.init();
    }
}

fn serve(args: claydem::service::ServeArgs) -> Result<(), String> {
    init_logging();
    let config = args.into_config();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| e.to_string())?;
    runtime
        .block_on(claydem::service::run(config))
        .map_err(|e| e.to_string())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let outcome = match cli.command {
        Command::Run { spec, model, quiet } => run(spec, model, quiet),
        Command::Serve(args) => serve(args),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

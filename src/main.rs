//! The claydem command line: `run` a job spec, `serve` the HTTP service, `predict`, `sweep`,
//! `bench`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

use clap::{Parser, Subcommand};

use claydem::dem::spec::{Scheme, SolverSpec, StripRule};
use claydem::dem::{self, JobSpec, Model};

/// Progress reports `claydem run` waits for before its bar shows an estimate of the time left.
const PACE_REPORTS: u32 = 3;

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
        /// Job spec: a JSON file, or - for stdin.
        spec: PathBuf,
        /// Override the spec's model.
        #[arg(long, value_parser = spec_enum(&Model::ALL, Model::name))]
        model: Option<Model>,
        /// No progress bar on stderr.
        #[arg(long)]
        quiet: bool,
        /// Print the spec's hash (the key the server caches and gathers results by) and exit.
        #[arg(long)]
        hash: bool,
        /// Write every progress report (each 200 steps of a DEM stage, and each stage's end) to
        /// this file as JSON lines: stage, stages, step, void_ratio, unbalanced_ratio, fraction,
        /// elapsed_s (the seconds of work so far). The convergence history of each stage, to see where its steps go. Each line is written
        /// as it comes, so `tail -f` follows a long run.
        #[arg(long, value_name = "FILE")]
        trace: Option<PathBuf>,
        /// Keep the run's state after every stage and every 5000 steps of a stage in this file
        /// (written to FILE.tmp, then renamed over it, so it is always whole), and if it exists,
        /// go on from it: a run stopped by a kill, a crash or a reboot resumes where it was kept
        /// and ends with the uninterrupted run's result (but for the wall time). The file is removed
        /// when the run ends; one of another spec is refused. A resumed run appends to --trace.
        #[arg(long, value_name = "FILE")]
        checkpoint: Option<PathBuf>,
    },
    /// Serve the HTTP API and the status page (see api/openapi.yaml).
    Serve(claydem::service::ServeArgs),
    /// Predict Cc and Cs of a mixture: from a server's finished DEM runs (--server), else the
    /// theory model locally. Prints the prediction JSON.
    Predict(PredictArgs),
    /// Run a spec at several montmorillonite fractions and seeds locally and print the table
    /// fraction → Cc, Cs mean ± std beside the theory.
    Sweep(SweepArgs),
    /// Measure DEM throughput (segment-steps/s) against size and threads; markdown on stdout.
    /// With --speed-error: wall time against the error of Cc, Cs and e over a ladder of
    /// resolutions of the reference scene, written as a markdown report with an SVG plot.
    Bench(BenchArgs),
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Plate counts of the random 50 % mixture to measure (throughput).
    #[arg(long, value_delimiter = ',', default_value = "125,500,2000,5000")]
    particles: Vec<u32>,
    /// Steps per measurement (throughput).
    #[arg(long, default_value_t = 200)]
    steps: u64,
    /// Untimed steps before each measurement, beyond the first (throughput): 0 times the loose
    /// sample's fall into its first stage, a few thousand the slow settling where a run spends
    /// most steps.
    #[arg(long, default_value_t = 0, conflicts_with = "speed_error")]
    warmup: u64,
    /// Timed windows of --steps steps per size (throughput), 1 and 2 threads taking turns; the
    /// window that took least time on both is reported, as spells of slowness of the machine
    /// only ever lengthen a window.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100), conflicts_with = "speed_error")]
    repeats: u32,
    /// Relaxation scheme of the throughput runs (default: the spec default, adaptive damping).
    #[arg(long, value_parser = spec_enum(&Scheme::ALL, Scheme::name), conflicts_with = "speed_error")]
    scheme: Option<Scheme>,
    /// Strip rule of the throughput runs (default: the spec default).
    #[arg(long, value_parser = spec_enum(&StripRule::ALL, StripRule::name), conflicts_with = "speed_error")]
    strip_rule: Option<StripRule>,
    /// Run the speed-against-error ladder (issue #7) instead of the throughput table.
    #[arg(long)]
    speed_error: bool,
    /// Particles of the base rung of the ladder.
    #[arg(long, default_value_t = 1000, requires = "speed_error")]
    base_particles: u32,
    /// Step budget per stage on every rung (default: the spec default).
    #[arg(long, requires = "speed_error")]
    max_steps: Option<u64>,
    /// Loading stages, kPa, comma-separated (default: the spec default).
    #[arg(
        long,
        visible_alias = "stages",
        value_delimiter = ',',
        requires = "speed_error"
    )]
    stages_kpa: Option<Vec<f64>>,
    /// Unloading stages, kPa, comma-separated (default: the spec default).
    #[arg(
        long,
        visible_alias = "unloading",
        value_delimiter = ',',
        requires = "speed_error"
    )]
    unloading_kpa: Option<Vec<f64>>,
    /// Seeds at the base resolution for the spread of Cc and Cs.
    #[arg(long, default_value_t = 3, requires = "speed_error")]
    seeds: u64,
    /// Step budget per stage of the reference rung (default: the larger of the spec default and
    /// 2.5 × --max-steps).
    #[arg(long, requires = "speed_error")]
    reference_max_steps: Option<u64>,
    /// Markdown report; the SVG plot is written beside it with the extension .svg.
    #[arg(
        long,
        default_value = "docs/speed-vs-error.md",
        requires = "speed_error"
    )]
    out: PathBuf,
}

#[derive(clap::Args)]
struct PredictArgs {
    /// Dry-mass fraction of montmorillonite, 0..=1.
    #[arg(long)]
    montmorillonite_fraction: f64,
    /// Pore-fluid concentration, mol/L.
    #[arg(long, visible_alias = "concentration")]
    concentration_mol_per_l: Option<f64>,
    /// Ion valence.
    #[arg(long)]
    valence: Option<u32>,
    /// Temperature, K.
    #[arg(long, visible_alias = "temperature")]
    temperature_k: Option<f64>,
    /// Plates in the sample.
    #[arg(long)]
    particles: Option<u32>,
    /// Base URL of a claydem server, e.g. http://127.0.0.1:8080.
    #[arg(long, env = "CLAYDEM_SERVER")]
    server: Option<String>,
    /// Ask the server to queue the DEM runs of this spec.
    #[arg(long)]
    refine: bool,
    /// Bearer token of the server (for --refine).
    #[arg(long, env = "CLAYDEM_TOKEN", hide_env_values = true)]
    token: Option<String>,
}

#[derive(clap::Args)]
struct SweepArgs {
    /// Base job spec (JSON file, or - for stdin).
    spec: PathBuf,
    /// Montmorillonite fractions, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    fractions: Vec<f64>,
    /// Seeds per fraction: the spec's seed, seed+1, ...
    #[arg(long, default_value_t = 1)]
    seeds: u64,
    /// Print the table as CSV.
    #[arg(long)]
    csv: bool,
    /// No progress bars on stderr.
    #[arg(long)]
    quiet: bool,
    /// After the table, one line per run (stages converged, segment-steps, wall time, Cc, Cs,
    /// largest transient overlap) and the totals: how much of the answer converged, at what
    /// cost, to compare solver settings over a set of samples.
    #[arg(long, conflicts_with = "csv")]
    runs: bool,
}

/// A clap value parser for one of the spec's enums: `--help` lists the spec's names of `all`,
/// and a name parses to the value it names, so the command line and the spec cannot disagree.
fn spec_enum<T: Copy + Send + Sync + 'static>(
    all: &'static [T],
    name: fn(T) -> &'static str,
) -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(all.iter().map(|&v| name(v))).map(move |s| {
        *all.iter()
            .find(|&&v| name(v) == s)
            .expect("the parser accepts only listed names")
    })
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

fn run(
    spec: PathBuf,
    model: Option<Model>,
    quiet: bool,
    hash: bool,
    trace: Option<PathBuf>,
    checkpoint: Option<PathBuf>,
) -> Result<(), String> {
    let mut spec = read_spec(&spec)?;
    if let Some(m) = model {
        spec.model = m;
    }
    if hash {
        println!("{}", spec.canonical_hash());
        return Ok(());
    }
    // The estimate of the time left shows only once the run has a pace to go on: before a few
    // reports of progress indicatif has no rate and would print "up to ~0s left".
    let style = |template: &str| {
        indicatif::ProgressStyle::with_template(template)
            .expect("valid template")
            .progress_chars("=> ")
    };
    let with_eta = style("{elapsed_precise} [{bar:40}] {percent:>3}% up to ~{eta} left · {msg}");
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(style("{elapsed_precise} [{bar:40}] {percent:>3}% · {msg}"));
        b
    };
    let resume = checkpoint
        .as_deref()
        .map(read_checkpoint)
        .transpose()?
        .flatten();
    if let (Some(c), Some(path)) = (&resume, &checkpoint) {
        let steps = c.in_stage.as_ref().map_or(0, |s| s.stage.steps);
        let at = if steps > 0 {
            format!("at step {steps} of stage {}", c.next_stage() + 1)
        } else {
            format!("after stage {}", c.next_stage())
        };
        eprintln!(
            "resuming {at} from {} ({:.0} s of work before)",
            path.display(),
            c.elapsed_s
        );
        // Start the bar where the run goes on, so its estimate of the time left is the pace of
        // this run, not the jump to the work kept.
        let stages = spec.loading.stage_count().max(1) as f64;
        let budget = spec.solver.max_steps_per_stage.max(1) as f64;
        let done = (c.next_stage() as f64 + steps as f64 / budget) / stages;
        bar.set_position((done * 1000.0) as u64);
        bar.reset_eta();
    }
    let mut trace = trace
        .map(|path| {
            std::fs::OpenOptions::new()
                .write(true)
                .create(true)
                .append(resume.is_some())
                .truncate(resume.is_none())
                .open(&path)
                .map(std::io::BufWriter::new)
                .map_err(|e| format!("--trace {}: {e}", path.display()))
        })
        .transpose()?;
    let mut trace_error = None;
    let cancel = AtomicBool::new(false);
    // Seconds of work a trace line stands at, counted like the result's wall time: the stages
    // kept in the checkpoint and this run's.
    let started = std::time::Instant::now();
    let before = resume.as_ref().map_or(0.0, |c| c.elapsed_s);
    let mut reports = 0u32;
    let mut on_progress = |p: &dem::Progress| {
        if let Some(w) = trace.as_mut() {
            let line = TraceLine {
                progress: p,
                elapsed_s: before + started.elapsed().as_secs_f64(),
            };
            let line = serde_json::to_writer(&mut *w, &line)
                .map_err(|e| e.to_string())
                .and_then(|()| std::io::Write::write_all(w, b"\n").map_err(|e| e.to_string()))
                // Each report reaches the file whole as it comes: `tail -f` follows a long run,
                // and a run that is killed leaves only complete lines.
                .and_then(|()| std::io::Write::flush(w).map_err(|e| e.to_string()));
            if let Err(e) = line {
                trace_error.get_or_insert(e);
            }
        }
        bar.set_position((p.fraction * 1000.0) as u64);
        reports += 1;
        if reports == PACE_REPORTS {
            bar.set_style(with_eta.clone());
        }
        bar.set_message(format!(
            "stage {}/{} step {} e={:.4} ratio={:.1e}",
            p.stage + 1,
            p.stages,
            p.step,
            p.void_ratio,
            p.unbalanced_ratio
        ));
    };
    let mut keep = |c: &dem::Checkpoint| {
        if let Some(path) = checkpoint.as_deref() {
            // A checkpoint that cannot be written costs the run nothing but the chance to
            // resume: say so and go on.
            if let Err(e) = write_checkpoint(path, c) {
                bar.suspend(|| eprintln!("warning: --checkpoint {}: {e}", path.display()));
            }
        }
    };
    let result = dem::run_from(&spec, &mut on_progress, &cancel, resume.as_ref(), &mut keep)
        .map_err(|e| match &checkpoint {
            Some(path) if resume.is_some() => format!("--checkpoint {}: {e}", path.display()),
            _ => e.to_string(),
        })?;
    bar.finish_and_clear();
    if let Some(mut w) = trace {
        std::io::Write::flush(&mut w).map_err(|e| format!("--trace: {e}"))?;
    }
    if let Some(e) = trace_error {
        return Err(format!("--trace: {e}"));
    }
    println!(
        "{}",
        serde_json::to_string_pretty(&result).map_err(|e| e.to_string())?
    );
    if let Some(path) = checkpoint.filter(|p| p.exists()) {
        std::fs::remove_file(&path).map_err(|e| format!("--checkpoint {}: {e}", path.display()))?;
    }
    Ok(())
}

/// One line of `claydem run --trace`: a progress report and the seconds of work it stands at.
#[derive(serde::Serialize)]
struct TraceLine<'a> {
    #[serde(flatten)]
    progress: &'a dem::Progress,
    elapsed_s: f64,
}

/// The checkpoint in `path`, or None if there is none yet.
fn read_checkpoint(path: &std::path::Path) -> Result<Option<dem::Checkpoint>, String> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("--checkpoint {}: {e}", path.display())),
    };
    serde_json::from_str(&text).map(Some).map_err(|e| {
        format!(
            "--checkpoint {}: not a claydem checkpoint ({e}); remove it to start afresh",
            path.display()
        )
    })
}

/// Write checkpoint `c` to `path` whole: to `path`.tmp, then renamed over `path`.
fn write_checkpoint(path: &std::path::Path, c: &dem::Checkpoint) -> Result<(), String> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let json = serde_json::to_vec(c).map_err(|e| e.to_string())?;
    let mut file = std::fs::File::create(&tmp).map_err(|e| e.to_string())?;
    std::io::Write::write_all(&mut file, &json).map_err(|e| e.to_string())?;
    // On disk before it replaces the last one: a reboot must not leave a torn checkpoint.
    file.sync_all().map_err(|e| e.to_string())?;
    std::fs::rename(&tmp, path).map_err(|e| e.to_string())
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

fn predict(a: PredictArgs) -> Result<(), String> {
    let mut q = vec![(
        "montmorillonite_fraction".to_string(),
        a.montmorillonite_fraction.to_string(),
    )];
    let opt = |name: &str, v: Option<String>| v.map(|v| (name.to_string(), v));
    q.extend(opt(
        "concentration_mol_per_l",
        a.concentration_mol_per_l.map(|v| v.to_string()),
    ));
    q.extend(opt("valence", a.valence.map(|v| v.to_string())));
    q.extend(opt("temperature_k", a.temperature_k.map(|v| v.to_string())));
    q.extend(opt("particles", a.particles.map(|v| v.to_string())));
    let Some(server) = a.server else {
        if a.refine {
            return Err("--refine needs --server".into());
        }
        let params = q.into_iter().collect();
        let spec = claydem::service::predict::spec_from_params(&params, |_| Ok(()))
            .map_err(|e| e.error)?;
        let f = spec.mixture.montmorillonite_fraction;
        let theory = claydem::service::sweeps::theory_at(&spec, f);
        let out = claydem::service::predict::predict(f, &[], theory).to_json(&spec, &[]);
        println!(
            "{}",
            serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?
        );
        return Ok(());
    };
    if a.refine {
        q.push(("refine".into(), "true".into()));
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| e.to_string())?;
    runtime.block_on(async move {
        let url = format!("{}/api/predict", server.trim_end_matches('/'));
        let mut req = reqwest::Client::new().get(&url).query(&q);
        if let Some(t) = a.token {
            req = req.bearer_auth(t);
        }
        let resp = req.send().await.map_err(|e| format!("{url}: {e}"))?;
        let status = resp.status();
        let body: serde_json::Value = resp.json().await.map_err(|e| format!("{url}: {e}"))?;
        if !status.is_success() {
            return Err(format!(
                "{status}: {}",
                body["error"].as_str().unwrap_or("request failed")
            ));
        }
        println!(
            "{}",
            serde_json::to_string_pretty(&body).map_err(|e| e.to_string())?
        );
        Ok(())
    })
}

fn sweep(a: SweepArgs) -> Result<(), String> {
    use claydem::service::{stats, sweeps};
    use rayon::prelude::*;
    let base = read_spec(&a.spec)?;
    if let Some(f) = a.fractions.iter().find(|f| !(0.0..=1.0).contains(*f)) {
        return Err(format!("--fractions: {f} is not a fraction from 0 to 1"));
    }
    if a.seeds == 0 {
        return Err("--seeds must be at least 1".into());
    }
    let specs = sweeps::member_specs(&base, &a.fractions, a.seeds);
    let bars = indicatif::MultiProgress::new();
    if a.quiet {
        bars.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let style =
        indicatif::ProgressStyle::with_template("{prefix:>18} [{bar:30}] {percent:>3}% {msg}")
            .expect("valid template")
            .progress_chars("=> ");
    let outcomes: Vec<(f64, u64, Result<dem::JobResult, dem::RunError>)> = specs
        .par_iter()
        .map(|spec| {
            let bar = bars.add(indicatif::ProgressBar::new(1000));
            bar.set_style(style.clone());
            bar.set_prefix(format!(
                "w={} seed={}",
                spec.mixture.montmorillonite_fraction, spec.sample.seed
            ));
            let cancel = AtomicBool::new(false);
            let mut on_progress = |p: &dem::Progress| {
                bar.set_position((p.fraction * 1000.0) as u64);
                bar.set_message(format!("stage {}/{}", p.stage + 1, p.stages));
            };
            let r = dem::run(spec, &mut on_progress, &cancel);
            bar.finish_with_message(match &r {
                Ok(_) => "done".to_string(),
                Err(e) => format!("failed: {e}"),
            });
            (spec.mixture.montmorillonite_fraction, spec.sample.seed, r)
        })
        .collect();
    let mut runs = Vec::new();
    for (fraction, seed, r) in &outcomes {
        match r {
            Ok(res) => {
                for (name, fit) in [("Cc", res.cc), ("Cs", res.cs)] {
                    if let Some(f) = fit.filter(|f| f.unconverged_points > 0) {
                        eprintln!(
                            "warning: fraction {fraction} seed {seed}: {} of the {} stages {name} fits \
                             did not converge: an estimate",
                            f.unconverged_points, f.points
                        );
                    }
                }
                runs.push(stats::Run {
                    fraction: *fraction,
                    cc: res.cc.as_ref().map(stats::Index::of),
                    cs: res.cs.as_ref().map(stats::Index::of),
                })
            }
            Err(e) => eprintln!("warning: fraction {fraction} seed {seed}: {e}"),
        }
    }
    let theory: Vec<_> = a
        .fractions
        .iter()
        .map(|&f| sweeps::theory_at(&base, f))
        .collect();
    let rows = stats::table(&a.fractions, &runs, &theory);
    if a.csv {
        print!("{}", stats::table_csv(&rows));
        return Ok(());
    }
    let pm = |m: Option<stats::MeanStd>| {
        m.map_or("-".to_string(), |m| match m.estimates {
            0 => format!("{:.4} ± {:.4}", m.mean, m.std),
            k => format!("{:.4} ± {:.4} ({k} est.)", m.mean, m.std),
        })
    };
    let num = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
    println!(
        "{:>9} {:>4} {:>26} {:>26} {:>10} {:>10}",
        "fraction", "runs", "Cc", "Cs", "theory Cc", "theory Cs"
    );
    for r in &rows {
        println!(
            "{:>9} {:>4} {:>26} {:>26} {:>10} {:>10}",
            r.montmorillonite_fraction,
            r.runs,
            pm(r.cc),
            pm(r.cs),
            num(r.theory.cc),
            num(r.theory.cs)
        );
    }
    if a.runs {
        println!();
        print!("{}", run_lines(&outcomes));
    }
    Ok(())
}

/// `sweep --runs`: one line per run in the order run, then the stages converged and the
/// segment-steps over all the runs that finished.
fn run_lines(outcomes: &[(f64, u64, Result<dem::JobResult, dem::RunError>)]) -> String {
    let mut out = format!(
        "{:>9} {:>6} {:>9} {:>13} {:>8} {:>8} {:>8} {:>11}\n",
        "fraction", "seed", "converged", "segment-steps", "wall s", "Cc", "Cs", "max overlap"
    );
    let (mut conv, mut stages, mut work) = (0, 0, 0u64);
    let index =
        |f: &Option<dem::result::IndexFit>| f.map_or("-".into(), |f| format!("{:.4}", f.value));
    for (fraction, seed, r) in outcomes {
        match r {
            Ok(res) => {
                let c = res.curve.iter().filter(|p| p.converged).count();
                let overlap = res
                    .curve
                    .iter()
                    .map(|p| p.max_overlap_ratio)
                    .fold(0.0, f64::max);
                out.push_str(&format!(
                    "{fraction:>9} {seed:>6} {:>9} {:>13.3e} {:>8.1} {:>8} {:>8} {overlap:>11.3}\n",
                    format!("{c}/{}", res.curve.len()),
                    res.segment_steps as f64,
                    res.wall_time_s,
                    index(&res.cc),
                    index(&res.cs),
                ));
                conv += c;
                stages += res.curve.len();
                work += res.segment_steps;
            }
            Err(e) => out.push_str(&format!("{fraction:>9} {seed:>6} failed: {e}\n")),
        }
    }
    out.push_str(&format!(
        "converged {conv} of {stages} stages in {:.3e} segment-steps\n",
        work as f64
    ));
    out
}

fn bench(a: BenchArgs) -> Result<(), String> {
    if !a.speed_error {
        let scheme = a.scheme.unwrap_or_default();
        let rule = a.strip_rule.unwrap_or(SolverSpec::default().strip_rule);
        return claydem::bench::report(&a.particles, a.steps, a.warmup, a.repeats, scheme, rule)
            .map(|t| println!("{t}"));
    }
    if a.seeds == 0 {
        return Err("--seeds must be at least 1".into());
    }
    let opts = claydem::bench::speed_error::Options {
        base_particles: a.base_particles,
        max_steps: a.max_steps,
        stages_kpa: a.stages_kpa,
        unloading_kpa: a.unloading_kpa,
        seeds: a.seeds,
        reference_max_steps: a.reference_max_steps,
    };
    let command_line = std::iter::once("claydem".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    let md = claydem::bench::speed_error::run(&opts, &command_line, &a.out)?;
    println!("{md}");
    eprintln!("wrote {}", a.out.display());
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let outcome = match cli.command {
        Command::Run {
            spec,
            model,
            quiet,
            hash,
            trace,
            checkpoint,
        } => run(spec, model, quiet, hash, trace, checkpoint),
        Command::Serve(args) => serve(args),
        Command::Predict(args) => predict(args),
        Command::Sweep(args) => sweep(args),
        Command::Bench(a) => bench(a),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

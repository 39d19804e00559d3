//! `pbrl labels`: a run's human-label store (`RUN/labels.sqlite`, clips in `RUN/clips/`):
//! serve it for labelling, export it, import labels into it.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use clap::Subcommand;
use pbrl_human::server::{ServerConfig, start};
use pbrl_human::store::LabelStore;

#[derive(Subcommand)]
pub enum LabelsCommand {
    /// Serve the labelling page for the store's pending queries until Ctrl-C.
    Serve {
        /// The run folder (or any folder) holding labels.sqlite and clips/.
        run: PathBuf,
        /// Address to listen on; anything but 127.0.0.1 needs --token.
        #[arg(long, default_value = "127.0.0.1:8377")]
        bind: String,
        #[arg(long)]
        token: Option<String>,
        #[arg(long, default_value = "")]
        task: String,
        #[arg(
            long,
            default_value = "Which of the two clips shows the better behaviour?"
        )]
        instruction: String,
    },
    /// Write every live label as JSONL (`.jsonl`) or CSV (`.csv`).
    Export {
        run: PathBuf,
        #[arg(long)]
        out: PathBuf,
    },
    /// Add the labels of a JSONL export to the store's queries (matched by round and pair).
    Import { run: PathBuf, file: PathBuf },
}

fn open(run: &std::path::Path) -> Result<LabelStore> {
    Ok(pbrl::run::open_labels(run)?)
}

pub fn run(cmd: &LabelsCommand) -> Result<()> {
    match cmd {
        LabelsCommand::Serve {
            run,
            bind,
            token,
            task,
            instruction,
        } => {
            let store = Arc::new(open(run)?);
            let bind = bind
                .parse()
                .with_context(|| format!("--bind {bind}: give an address like 127.0.0.1:8377"))?;
            let server = start(
                ServerConfig {
                    bind,
                    token: token.clone(),
                    task: task.clone(),
                    instruction: instruction.clone(),
                    budget: pbrl::run::feedback_budget(run),
                    clips: run.join("clips"),
                    waiting: "not running (labels are kept for the next start)".into(),
                },
                Arc::clone(&store),
            )?;
            let p = store.progress()?;
            println!(
                "labelling page on http://{}/{} ({} pending of {} asked); Ctrl-C stops",
                server.addr,
                token
                    .as_ref()
                    .map_or(String::new(), |t| format!("?token={t}")),
                p.pending,
                p.asked
            );
            let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
            for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
                signal_hook::flag::register(sig, Arc::clone(&stop))?;
            }
            while !stop.load(std::sync::atomic::Ordering::SeqCst) {
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
            drop(server);
            Ok(())
        }
        LabelsCommand::Export { run, out } => {
            let store = open(run)?;
            let text = match out.extension().and_then(|e| e.to_str()) {
                Some("jsonl") => store.export_jsonl()?,
                Some("csv") => store.export_csv()?,
                _ => bail!("--out {}: end it in .jsonl or .csv", out.display()),
            };
            std::fs::write(out, &text)
                .with_context(|| format!("cannot write {}", out.display()))?;
            println!(
                "wrote {} labels to {}",
                text.lines()
                    .count()
                    .saturating_sub(usize::from(out.extension().is_some_and(|e| e == "csv"))),
                out.display()
            );
            Ok(())
        }
        LabelsCommand::Import { run, file } => {
            let store = open(run)?;
            let text = std::fs::read_to_string(file)
                .with_context(|| format!("cannot read {}", file.display()))?;
            let n = store.import_jsonl(file, &text)?;
            println!("imported {n} labels from {}", file.display());
            Ok(())
        }
    }
}

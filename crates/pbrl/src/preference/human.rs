//! The human teacher in the loop: each queried pair is rendered into one side-by-side looping
//! clip (left = the first segment, right = the second; one image, so the two halves are always
//! the same length and in sync), the pairs become a round in the run's label store
//! (`RUN/labels.sqlite`), and the trainer waits (paused) until every pair of the round has an
//! answer from the labelling page (`pbrl_human::server`), which runs for the whole run.
//!
//! A restarted run resumes: the same round is asked again with the same pairs (the loop is
//! deterministic up to the query), the store hands back the answers already given, and only the
//! rest is shown.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use pbrl_human::server::{Server, ServerConfig};
use pbrl_human::store::{Answer, LabelStore};
use pbrl_sim::render::{Frame, write_apng};
use pbrl_sim::{Env, EnvState};
use serde::{Deserialize, Serialize};

use crate::error::{PbrlError, Result};
use crate::preference::segments::Segment;

/// How a person answers (`human.interface`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Interface {
    /// The labelling page in a browser.
    Web,
    /// Each pair's clip written to a file, the answer typed in the terminal (SSH sessions).
    Terminal,
}

/// What the trainer does while a round waits for a person (`human.while_waiting`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WhileWaiting {
    /// Nothing: the run is deterministic given the answers.
    Pause,
    /// Keep acting and updating SAC on the current reward model; apply the answers at the
    /// step they are complete.
    Train,
}

/// `[human]`: where the labelling page listens and how clips look.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HumanConfig {
    /// `web` (the labelling page) or `terminal` (for SSH sessions: each pair's clip is written
    /// to a file and the answer read from the terminal: 0, 1, = or anything else to skip).
    pub interface: Interface,
    /// Address of the labelling page; anything but 127.0.0.1 needs `token`.
    pub bind: String,
    /// Secret the page and its API ask for (`?token=…`); required when `bind` is not 127.0.0.1.
    pub token: Option<String>,
    /// What the page asks; empty = a sentence from the task name.
    pub instruction: String,
    /// Size of each half of a clip, and its frame rate.
    pub width: usize,
    pub height: usize,
    pub fps: u16,
    /// What the trainer does while a round waits for a person: `pause` (nothing, the run is
    /// deterministic given the answers) or `train` (keep acting and updating SAC on the current
    /// reward model, apply the answers at the step they are complete; the first round always
    /// pauses: before it there is no learned reward to train on).
    pub while_waiting: WhileWaiting,
}

impl Default for HumanConfig {
    fn default() -> Self {
        HumanConfig {
            interface: Interface::Web,
            bind: "127.0.0.1:8377".into(),
            token: None,
            instruction: String::new(),
            width: 240,
            height: 180,
            fps: 25,
            while_waiting: WhileWaiting::Pause,
        }
    }
}

impl HumanConfig {
    /// This section's problems, each as "key = value: must be …"; the address only matters
    /// when a person answers through the page (`asked`: `teacher.human`).
    pub fn validate(&self, asked: bool, errs: &mut Vec<String>) {
        let mut need = |ok: bool, key: &str, value: String, allowed: &str| {
            crate::error::need(errs, ok, key, value, allowed)
        };
        for (key, v) in [("human.width", self.width), ("human.height", self.height)] {
            need(v >= 16, key, v.to_string(), ">= 16 pixels");
        }
        need(self.fps >= 1, "human.fps", self.fps.to_string(), ">= 1");
        if asked && self.interface == Interface::Web {
            match self.bind.parse::<std::net::SocketAddr>() {
                Err(_) => need(
                    false,
                    "human.bind",
                    format!("\"{}\"", self.bind),
                    "an address and port, e.g. \"127.0.0.1:8377\"",
                ),
                Ok(addr) => need(
                    addr.ip().is_loopback() || self.token.as_deref().is_some_and(|t| !t.is_empty()),
                    "human.bind",
                    format!("\"{}\"", self.bind),
                    "a loopback address unless human.token is set: any other address exposes \
                     the labelling page beyond this machine",
                ),
            }
        }
    }
}

pub fn instruction_for(task: &str) -> String {
    let manipulation = match task {
        "button-press" => Some("presses the button in"),
        "door-open" => Some("pulls the door open"),
        "door-unlock" => Some("turns the lock open"),
        "drawer-open" => Some("pulls the drawer out"),
        "window-open" => Some("slides the window open"),
        "sweep-into" => Some("sweeps the puck into the hole"),
        "hammer" => Some("drives the nail in with the hammer"),
        _ => None,
    };
    if let Some(goal) = manipulation {
        return format!("Which clip shows the arm that {goal} better?");
    }
    let goal = match task.split('-').nth(1) {
        Some("walk") => "walks forward better",
        Some("run") => "runs forward faster",
        Some("stand") => "stands upright better",
        Some("swingup") => "swings the pole up and keeps it balanced better",
        _ => "does the task better",
    };
    format!(
        "Which clip shows the {} that {goal}?",
        task.split('-').next().unwrap_or(task)
    )
}

pub struct HumanTeacher {
    pub store: Arc<LabelStore>,
    /// The labelling page; `None` for the terminal interface.
    server: Option<Server>,
    clip_env: Box<dyn Env>,
    clips: PathBuf,
    config: HumanConfig,
    /// Seconds spent rendering clips so far (the cost the trainer pays per query).
    pub render_seconds: f64,
}

fn human_err(path: &Path, e: impl std::fmt::Display) -> PbrlError {
    PbrlError::Human {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

impl HumanTeacher {
    /// Opens the run's label store and starts the labelling page.
    pub fn start(task: &str, config: &HumanConfig, run: &Path, budget: i64) -> Result<Self> {
        let clips = run.join("clips");
        std::fs::create_dir_all(&clips).map_err(crate::error::io(&clips))?;
        let store = Arc::new(
            LabelStore::open(&run.join(crate::io::files::LABELS)).map_err(|e| human_err(run, e))?,
        );
        let bind = config.bind.parse().map_err(|_| {
            human_err(
                run,
                format!(
                    "human.bind = \"{}\" is not an address; use e.g. 127.0.0.1:8377",
                    config.bind
                ),
            )
        })?;
        let instruction = if config.instruction.is_empty() {
            instruction_for(task)
        } else {
            config.instruction.clone()
        };
        if config.interface == Interface::Terminal {
            println!(
                "terminal teacher: clips go to {}; answer each pair here",
                clips.display()
            );
            return Ok(HumanTeacher {
                store,
                server: None,
                clip_env: pbrl_sim::make_for_clips(task)?,
                clips,
                config: config.clone(),
                render_seconds: 0.0,
            });
        }
        let server = pbrl_human::server::start(
            ServerConfig {
                bind,
                token: config.token.clone(),
                task: task.to_string(),
                instruction,
                budget,
                clips: clips.clone(),
                waiting: if config.while_waiting == WhileWaiting::Train {
                    "training on the current reward model (the first round waits)".into()
                } else {
                    "paused until this round is labelled".into()
                },
            },
            Arc::clone(&store),
        )
        .map_err(|e| human_err(run, e))?;
        println!(
            "human teacher: label at http://{}/{}",
            server.addr,
            config
                .token
                .as_ref()
                .map_or(String::new(), |t| format!("?token={t}"))
        );
        Ok(HumanTeacher {
            store,
            server: Some(server),
            clip_env: pbrl_sim::make_for_clips(task)?,
            clips,
            config: config.clone(),
            render_seconds: 0.0,
        })
    }

    /// Where the labelling page listens (`None` for the terminal interface).
    pub fn address(&self) -> Option<std::net::SocketAddr> {
        self.server.as_ref().map(|s| s.addr)
    }

    /// The terminal interface: for each pending query of the round, print its clip's path, read
    /// one answer line from stdin and store it (EOF leaves the rest pending).
    fn ask_terminal(&self, round: i64, ids: &[i64]) -> Result<()> {
        use std::io::BufRead;
        let who = std::env::var("USER").unwrap_or_else(|_| "terminal".into());
        let stdin = std::io::stdin();
        let pending = self
            .store
            .pending()
            .map_err(|e| human_err(&self.clips, e))?;
        for (pair, id) in ids.iter().enumerate() {
            if !pending.contains(id) {
                continue;
            }
            let clip = self
                .clips
                .join(pbrl_human::server::clip_name(round, pair as i64));
            println!(
                "pair {}/{}: open {} (left = 0, right = 1). Which is better? 0, 1, = (equal), anything else: can't tell",
                pair + 1,
                ids.len(),
                clip.display()
            );
            let t0 = Instant::now();
            let mut line = String::new();
            if stdin
                .lock()
                .read_line(&mut line)
                .map_err(crate::error::io(&clip))?
                == 0
            {
                return Ok(()); // end of input: the round stays pending
            }
            let answer = match line.trim() {
                "0" => Answer::Left,
                "1" => Answer::Right,
                "=" => Answer::Equal,
                _ => Answer::Skip,
            };
            self.store
                .label(*id, answer, &who, t0.elapsed().as_millis() as i64)
                .map_err(|e| human_err(&self.clips, e))?;
            println!("saved: {}", answer.as_str());
        }
        Ok(())
    }

    fn frames(&mut self, s: &Segment) -> Result<Vec<Frame>> {
        let (w, h) = (self.config.width, self.config.height);
        s.states
            .iter()
            .map(|st| {
                self.clip_env.restore_state(&EnvState {
                    physics: st.clone(),
                    steps: None,
                })?;
                let camera = self.clip_env.view_camera();
                Ok(self.clip_env.render(w, h, &camera)?)
            })
            .collect()
    }

    /// Renders the pair into `path` as one side-by-side APNG.
    pub fn render_clip(&mut self, a: &Segment, b: &Segment, path: &Path) -> Result<()> {
        let t0 = Instant::now();
        let (left, right) = (self.frames(a)?, self.frames(b)?);
        if left.is_empty() || left.len() != right.len() {
            return Err(human_err(
                path,
                "the segments carry no physics states to render (the run must record them: --teacher human)",
            ));
        }
        let frames: Vec<Frame> = left
            .iter()
            .zip(&right)
            .map(|(l, r)| Frame::side_by_side(l, r, 8))
            .collect();
        write_apng(path, &frames, self.config.fps)?;
        self.render_seconds += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Renders the clips of round `round` not rendered yet and puts its pairs in the store (a
    /// resumed run re-posts the same round: both steps are idempotent), then, for the terminal
    /// interface, asks each pending pair on stdin.
    pub fn post(&mut self, round: i64, step: i64, pairs: &[(Segment, Segment)]) -> Result<()> {
        // Each pair enters the store right after its clip is rendered: the page never shows a
        // query without its clip, and a person can start on the first pair while the others
        // render.
        let t0 = Instant::now();
        let mut rendered = 0;
        let mut ids = Vec::with_capacity(pairs.len());
        for (pair, (a, b)) in pairs.iter().enumerate() {
            let path = self
                .clips
                .join(pbrl_human::server::clip_name(round, pair as i64));
            if !path.exists() {
                self.render_clip(a, b, &path)?;
                rendered += 1;
            }
            let id = self
                .store
                .add_round_pair(round, pair as i64, step)
                .map_err(|e| human_err(&self.clips, e))?;
            ids.push(id);
        }
        let at = self
            .address()
            .map_or("this terminal".to_string(), |a| format!("http://{a}/"));
        println!(
            "human teacher: round {round} at step {step}: {} pairs ({rendered} clips rendered in {:.2} s); labels at {at}",
            ids.len(),
            t0.elapsed().as_secs_f64(),
        );
        if self.server.is_none() {
            self.ask_terminal(round, &ids)?;
        }
        Ok(())
    }

    /// Every answer of round `round`, in pair order, once the last one is given; `None` while
    /// some pair is unanswered.
    pub fn poll(&self, round: i64) -> Result<Option<Vec<crate::preference::teacher::Answer>>> {
        let taken = self
            .store
            .take_round(round)
            .map_err(|e| human_err(&self.clips, e))?;
        Ok(taken.map(|a| a.into_iter().map(answer_from_store).collect()))
    }

    /// Waits (the trainer paused) for every answer of round `round`. `None` if `stop` was set
    /// while waiting (the caller stops; the answers given so far stay in the store).
    pub fn wait(
        &self,
        round: i64,
        stop: &AtomicBool,
    ) -> Result<Option<Vec<crate::preference::teacher::Answer>>> {
        loop {
            if let Some(answers) = self.poll(round)? {
                return Ok(Some(answers));
            }
            if stop.load(Ordering::SeqCst) {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

/// A person's answer from the label store as the loop reads it.
pub fn answer_from_store(a: Answer) -> crate::preference::teacher::Answer {
    use crate::preference::buffer::Label;
    use crate::preference::teacher::Answer as Given;
    match a {
        Answer::Left => Given::Label(Label::First),
        Answer::Right => Given::Label(Label::Second),
        Answer::Equal => Given::Label(Label::Equal),
        Answer::Skip => Given::Skipped,
    }
}

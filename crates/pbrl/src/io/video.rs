//! Evaluation videos (`eval.video`): the first episode of every evaluation, rendered every
//! `eval.video_stride` steps from a copy of the task with plain rendering (no shadows,
//! reflections or multisampling: about a tenth of the cost with Mesa's software renderer) and
//! written as an animated PNG that plays in real time. APNG because browsers play it natively
//! and it needs no codec beyond the png crate the labelling page's clips already use;
//! `RUN/videos/index.html` shows them all, newest first.

use std::path::{Path, PathBuf};

use pbrl_sim::Env;
use pbrl_sim::render::{Frame, write_apng_video};
use serde::{Deserialize, Serialize};

use crate::error::{Result, io};

/// Evaluation videos (`eval_every` and `eval_episodes` say when and how much is evaluated).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalConfig {
    /// Write the first episode of every evaluation as an animated PNG,
    /// `RUN/videos/eval-step-NNNNNNNNN.png`, with `RUN/videos/index.html` to watch them in a
    /// browser (docs/videos.md says what one costs).
    pub video: bool,
    /// Frame size of the videos, at most MuJoCo's offscreen buffer (640x480).
    pub video_width: usize,
    /// Frame size of the videos, at most MuJoCo's offscreen buffer (640x480).
    pub video_height: usize,
    /// Render every this many steps (2: 20 frames per simulated second on walker's 40 Hz
    /// control); the video plays in real time.
    pub video_stride: usize,
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            video: false,
            video_width: 240,
            video_height: 180,
            video_stride: 2,
        }
    }
}

impl EvalConfig {
    /// This section's problems, each as "key = value: must be …".
    pub fn validate(&self, errs: &mut Vec<String>) {
        let mut need = |ok: bool, key: &str, value: String, allowed: &str| {
            crate::error::need(errs, ok, key, value, allowed)
        };
        need(
            (16..=640).contains(&self.video_width),
            "eval.video_width",
            self.video_width.to_string(),
            "16 to 640 (MuJoCo's offscreen buffer)",
        );
        need(
            (16..=480).contains(&self.video_height),
            "eval.video_height",
            self.video_height.to_string(),
            "16 to 480 (MuJoCo's offscreen buffer)",
        );
        need(
            self.video_stride >= 1,
            "eval.video_stride",
            self.video_stride.to_string(),
            ">= 1",
        );
    }
}

/// The folder of a run's videos.
pub const DIR: &str = "videos";

pub struct EvalVideo {
    env: Box<dyn Env>,
    config: EvalConfig,
    fps: u16,
    frames: Vec<Frame>,
}

impl EvalVideo {
    /// A renderer for `task`; renders one frame so that a machine without OpenGL, or a size the
    /// model's offscreen buffer cannot hold, is an error before the run starts.
    pub fn new(task: &str, config: &EvalConfig) -> Result<Self> {
        let mut env = pbrl_sim::make_for_clips(task)?;
        env.reset(0)?;
        let camera = env.view_camera();
        env.render(config.video_width, config.video_height, &camera)?;
        let dt = env.spec().control_timestep * config.video_stride as f64;
        let fps = (1.0 / dt).round().clamp(1.0, f64::from(u16::MAX)) as u16;
        Ok(EvalVideo {
            env,
            config: *config,
            fps,
            frames: Vec::new(),
        })
    }

    /// Frames per second of the videos (real time).
    pub fn fps(&self) -> u16 {
        self.fps
    }

    /// Called with the evaluated env after its reset (`t` = 0) and after each step `t`: renders
    /// the state every `video_stride` steps.
    pub fn capture(&mut self, eval_env: &dyn Env, t: usize) -> Result<()> {
        if !t.is_multiple_of(self.config.video_stride) {
            return Ok(());
        }
        self.env.restore_state(&eval_env.save_state())?;
        let camera = self.env.view_camera();
        let frame = self
            .env
            .render(self.config.video_width, self.config.video_height, &camera)?;
        self.frames.push(frame);
        Ok(())
    }

    /// Writes the captured episode as `RUN/videos/eval-step-NNNNNNNNN.png` and refreshes the
    /// index page; returns the video's path.
    pub fn finish(&mut self, run: &Path, step: usize) -> Result<PathBuf> {
        let dir = run.join(DIR);
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        let path = dir.join(file_name(step));
        // Written beside and renamed, so a crash never leaves half a video under the real name.
        let tmp = dir.join(format!(".{}.tmp", file_name(step)));
        write_apng_video(&tmp, &std::mem::take(&mut self.frames), self.fps)?;
        std::fs::rename(&tmp, &path).map_err(io(&path))?;
        write_index(&dir)?;
        Ok(path)
    }
}

pub fn file_name(step: usize) -> String {
    format!("eval-step-{step:09}.png")
}

/// `index.html`: every video of the folder, newest first, each under its step.
fn write_index(dir: &Path) -> Result<()> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map_err(io(dir))?
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with("eval-step-") && n.ends_with(".png"))
        .collect();
    names.sort();
    names.reverse();
    let mut html = String::from(
        "<!doctype html>\n<meta charset=\"utf-8\">\n<title>evaluation videos</title>\n\
         <style>body{font-family:sans-serif;margin:1em} figure{display:inline-block;margin:.5em}\
         figcaption{font-size:90%}</style>\n<h1>Evaluation videos</h1>\n\
         <p>First evaluation episode at each evaluation step (newest first); each plays in real time and loops.</p>\n",
    );
    for n in &names {
        let step = n
            .trim_start_matches("eval-step-")
            .trim_end_matches(".png")
            .trim_start_matches('0');
        let step = if step.is_empty() { "0" } else { step };
        html.push_str(&format!(
            "<figure><img src=\"{n}\" alt=\"step {step}\"><figcaption>step {step}</figcaption></figure>\n"
        ));
    }
    crate::io::checkpoint::write_atomic(&dir.join("index.html"), html.as_bytes())
}

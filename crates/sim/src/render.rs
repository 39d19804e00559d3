//! Rendering with MuJoCo's own renderer into an offscreen buffer of a headless EGL context
//! (Mesa's software rasteriser on machines without a GPU, the driver's EGL where there is one).

use std::io::BufWriter;
use std::path::Path;

use mujoco_rs::prelude::*;
use mujoco_rs::renderer::{MjRenderer, RendererError};

use crate::error::{Result, SimError};
use crate::physics::Physics;

/// Which camera to render from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Camera {
    /// MuJoCo's free camera, looking at the whole model (dm_control's `camera_id=-1`).
    Free,
    /// A fixed camera of the model by index (dmc2gym renders camera 0).
    Index(usize),
    /// A fixed camera by name.
    Named(String),
}

impl Camera {
    /// `free`, an index (`0`), or a camera name.
    pub fn parse(s: &str) -> Camera {
        match s {
            "free" | "-1" => Camera::Free,
            _ => s
                .parse()
                .map(Camera::Index)
                .unwrap_or_else(|_| Camera::Named(s.to_string())),
        }
    }
}

/// An RGB image, rows top to bottom, 3 bytes a pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

type PngWriter = png::Writer<BufWriter<std::fs::File>>;

/// An APNG of `frames.len()` frames of the first frame's size at `fps`, looping forever, its
/// header written; with the mapping of png's errors to this file's.
fn apng_writer<'a>(
    path: &'a Path,
    frames: &[Frame],
    fps: u16,
    color: png::ColorType,
) -> Result<(PngWriter, impl Fn(png::EncodingError) -> SimError + 'a)> {
    let io = move |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    };
    let png_err = move |e: png::EncodingError| io(std::io::Error::other(e.to_string()));
    let Some(first) = frames.first() else {
        return Err(io(std::io::Error::other(
            "an animation needs at least one frame",
        )));
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut enc = png::Encoder::new(
        BufWriter::new(file),
        first.width as u32,
        first.height as u32,
    );
    enc.set_color(color);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    enc.set_animated(frames.len() as u32, 0).map_err(&png_err)?;
    enc.set_frame_delay(1, fps.max(1)).map_err(&png_err)?;
    let w = enc.write_header().map_err(&png_err)?;
    Ok((w, png_err))
}

/// Writes `frames` (all the same size) as an animated PNG that loops forever at `fps`: browsers
/// play APNG natively, it is lossless, and it needs no codec beyond the png crate.
pub fn write_apng(path: &Path, frames: &[Frame], fps: u16) -> Result<()> {
    let (mut w, png_err) = apng_writer(path, frames, fps, png::ColorType::Rgb)?;
    for f in frames {
        w.write_image_data(&f.rgb).map_err(&png_err)?;
    }
    w.finish().map_err(&png_err)
}

/// Like [`write_apng`], for long videos: every frame after the first stores only the rectangle
/// that changed since the one before (APNG's sub-frames, `BlendOp::Source` over the kept
/// canvas), with the unchanged pixels inside it transparent (`BlendOp::Over`), so a static
/// background costs nothing; a viewer shows the same pictures.
pub fn write_apng_video(path: &Path, frames: &[Frame], fps: u16) -> Result<()> {
    let (mut out, png_err) = apng_writer(path, frames, fps, png::ColorType::Rgba)?;
    let (w, h) = (frames[0].width, frames[0].height);
    let io = |source| SimError::Io {
        path: path.to_path_buf(),
        source,
    };
    let opaque = |f: &Frame| -> Vec<u8> {
        f.rgb
            .chunks_exact(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect()
    };
    out.write_image_data(&opaque(&frames[0]))
        .map_err(&png_err)?;
    out.set_blend_op(png::BlendOp::Over).map_err(&png_err)?;
    for pair in frames.windows(2) {
        let (prev, next) = (&pair[0], &pair[1]);
        if (next.width, next.height) != (w, h) {
            return Err(io(std::io::Error::other("video frames differ in size")));
        }
        let px = |f: &Frame, x: usize, y: usize| {
            let i = 3 * (y * w + x);
            [f.rgb[i], f.rgb[i + 1], f.rgb[i + 2]]
        };
        // The changed rectangle; a frame equal to the one before keeps one pixel.
        let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
        for y in 0..h {
            for x in 0..w {
                if px(prev, x, y) != px(next, x, y) {
                    (x0, y0) = (x0.min(x), y0.min(y));
                    (x1, y1) = (x1.max(x + 1), y1.max(y + 1));
                }
            }
        }
        if x0 >= x1 {
            (x0, y0, x1, y1) = (0, 0, 1, 1);
        }
        let mut data = Vec::with_capacity(4 * (x1 - x0) * (y1 - y0));
        for y in y0..y1 {
            for x in x0..x1 {
                let p = px(next, x, y);
                if p == px(prev, x, y) {
                    data.extend_from_slice(&[0, 0, 0, 0]);
                } else {
                    data.extend_from_slice(&[p[0], p[1], p[2], 255]);
                }
            }
        }
        out.reset_frame_position().map_err(&png_err)?;
        out.set_frame_dimension((x1 - x0) as u32, (y1 - y0) as u32)
            .map_err(&png_err)?;
        out.set_frame_position(x0 as u32, y0 as u32)
            .map_err(&png_err)?;
        out.write_image_data(&data).map_err(&png_err)?;
    }
    out.finish().map_err(&png_err)
}

impl Frame {
    /// Writes the frame as an 8-bit RGB PNG.
    pub fn write_png(&self, path: &Path) -> Result<()> {
        let io = |source| SimError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::create(path).map_err(io)?;
        let mut enc =
            png::Encoder::new(BufWriter::new(file), self.width as u32, self.height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let png_err = |e: png::EncodingError| io(std::io::Error::other(e.to_string()));
        let mut w = enc.write_header().map_err(png_err)?;
        w.write_image_data(&self.rgb).map_err(png_err)?;
        w.finish().map_err(png_err)
    }

    /// `left` and `right` side by side with a `gap`-pixel white bar between (same height).
    pub fn side_by_side(left: &Frame, right: &Frame, gap: usize) -> Frame {
        let (h, w) = (
            left.height.min(right.height),
            left.width + gap + right.width,
        );
        let mut rgb = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            rgb.extend_from_slice(&left.rgb[y * left.width * 3..(y + 1) * left.width * 3]);
            rgb.extend(std::iter::repeat_n(255u8, gap * 3));
            rgb.extend_from_slice(&right.rgb[y * right.width * 3..(y + 1) * right.width * 3]);
        }
        Frame {
            width: w,
            height: h,
            rgb,
        }
    }

    /// Number of distinct colours: 1 for a blank frame.
    pub fn distinct_colours(&self) -> usize {
        let mut seen: Vec<[u8; 3]> = self
            .rgb
            .chunks_exact(3)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        seen.sort_unstable();
        seen.dedup();
        seen.len()
    }
}

/// An offscreen renderer for one model at one size.
pub struct Renderer {
    inner: MjRenderer,
    width: usize,
    height: usize,
}

fn gl_error(e: RendererError) -> SimError {
    SimError::NoGl {
        message: e.to_string(),
    }
}

fn unknown_camera(physics: &Physics, camera: &Camera) -> SimError {
    let name = match camera {
        Camera::Index(i) => i.to_string(),
        Camera::Named(n) => n.clone(),
        Camera::Free => "free".into(),
    };
    let ncam = physics.model().ffi().ncam as usize;
    let mut known = vec!["free".to_string()];
    known.extend((0..ncam).map(|i| i.to_string()));
    known.extend(physics.camera_names());
    SimError::UnknownCamera {
        task: physics.task().to_string(),
        name,
        known,
    }
}

/// The visual-only model edits of the clip copies (`make_for_clips`): no light casts a shadow,
/// no material reflects, no multisampling. With Mesa's software renderer these are most of a
/// frame's cost; physics is untouched.
pub fn plain_rendering(model: &mut MjModel) {
    for cast in model.light_castshadow_mut() {
        *cast = false;
    }
    for r in model.mat_reflectance_mut() {
        *r = 0.0;
    }
    model.vis_mut().quality.offsamples = 0;
}

impl Renderer {
    pub fn new(physics: &Physics, width: usize, height: usize) -> Result<Self> {
        let global = &physics.model().vis().global;
        let (max_w, max_h) = (global.offwidth as usize, global.offheight as usize);
        if width == 0 || height == 0 || width > max_w || height > max_h {
            return Err(SimError::RenderSize {
                width,
                height,
                message: format!(
                    "each side must be between 1 and the model's offscreen buffer, {max_w}x{max_h}"
                ),
            });
        }
        let inner = MjRenderer::builder()
            .width(width as u32)
            .height(height as u32)
            .build(physics.model())
            .map_err(gl_error)?;
        Ok(Renderer {
            inner,
            width,
            height,
        })
    }

    /// Renders with the renderer kept in `slot`, made on the first call and again when the size
    /// changes (an env keeps one per size it is asked for, not one per frame).
    pub fn render_cached(
        slot: &mut Option<Renderer>,
        physics: &mut Physics,
        width: usize,
        height: usize,
        camera: &Camera,
    ) -> Result<Frame> {
        let renderer = match slot.take() {
            Some(r) if r.size() == (width, height) => r,
            _ => Renderer::new(physics, width, height)?,
        };
        slot.insert(renderer).render(physics, camera)
    }

    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Renders the current state of `physics` from `camera`.
    pub fn render(&mut self, physics: &mut Physics, camera: &Camera) -> Result<Frame> {
        let ncam = physics.model().ffi().ncam as usize;
        let cam = match camera {
            Camera::Free => Some(MjvCamera::new_free(physics.model())),
            Camera::Index(i) => (*i < ncam).then(|| MjvCamera::new_fixed(*i)),
            Camera::Named(n) => physics.camera_id(n).map(MjvCamera::new_fixed),
        };
        let cam = cam.ok_or_else(|| unknown_camera(physics, camera))?;
        self.inner.set_camera(cam);
        self.inner.sync_data(physics.data_mut()).map_err(gl_error)?;
        self.inner.render().map_err(gl_error)?;
        let rgb = self
            .inner
            .rgb_flat()
            .ok_or_else(|| gl_error(RendererError::RgbDisabled))?
            .to_vec();
        Ok(Frame {
            width: self.width,
            height: self.height,
            rgb,
        })
    }
}

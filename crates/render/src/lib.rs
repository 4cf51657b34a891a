//! Offscreen frames of a MuJoCo simulation, and videos of them.
//!
//! [`Renderer`] is MuJoCo's own renderer (`mjr_render`, Debian's
//! libmujoco 2.2.2) in a GL context without a window: EGL on Mesa's
//! surfaceless platform, which renders in software on a machine without a
//! GPU (llvmpipe) and on the GPU's EGL driver where there is one. The C side
//! (`csrc/offscreen.c`) keeps MuJoCo's scene and context structs; this side
//! owns the handle and reads the caller's [`mujoco::Simulation`] without
//! changing it (its state is copied into a scratch `mjData`).
//!
//! [`Video`] pipes frames to `ffmpeg` (H.264 MP4, `yuv420p`, the format
//! papers and browsers play); [`write_png`] writes one frame.
//!
//! Frames are for looking at, not for comparing: the pixels depend on the GL
//! implementation, so no test compares them across machines.

use std::ffi::{c_char, c_int, c_uchar, CStr};
use std::io::Write;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

#[repr(C)]
struct RawRenderer {
    _private: [u8; 0],
}

extern "C" {
    fn crl_renderer_new(
        m: *const mujoco::ffi::mjModel,
        width: c_int,
        height: c_int,
        out: *mut *mut RawRenderer,
        err: *mut c_char,
        errlen: c_int,
    ) -> c_int;
    #[allow(clippy::too_many_arguments)]
    fn crl_renderer_render(
        r: *mut RawRenderer,
        m: *const mujoco::ffi::mjModel,
        d: *const mujoco::ffi::mjData,
        camera_id: c_int,
        lookat: *const f64,
        distance: f64,
        azimuth: f64,
        elevation: f64,
        rgb: *mut c_uchar,
    ) -> c_int;
    fn crl_renderer_free(r: *mut RawRenderer);
}

/// What can go wrong rendering or writing frames.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("offscreen rendering: {0}")]
    Context(String),
    #[error("camera: {0}")]
    Camera(#[from] mujoco::Error),
    #[error("the renderer was made for another model (with {made} bodies; this one has {got}): make one per model")]
    OtherModel { made: usize, got: usize },
    #[error("the GL context cannot be made current on this thread")]
    Render,
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
    #[error("PNG: {0}")]
    Png(#[from] png::EncodingError),
    #[error("ffmpeg: {0}")]
    Ffmpeg(String),
    #[error("size {0}")]
    Size(String),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Where the picture is taken from.
#[derive(Debug, Clone, PartialEq)]
pub enum Camera {
    /// A camera of the model by name (Meta-World's: `corner`, `corner2`,
    /// `corner3`, `topview`, `behindGripper`, `gripperPOV`). A camera whose
    /// up axis points down (Meta-World's corner cameras are defined so; their
    /// raw images are upside down) is turned by 180 degrees: world up is up.
    Named(String),
    /// A free camera looking at `lookat` from `distance`, `azimuth` and
    /// `elevation` degrees.
    Free { lookat: [f64; 3], distance: f64, azimuth: f64, elevation: f64 },
}

/// One RGB frame, 8 bits per channel, top row first.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

/// An offscreen renderer for one model. `Send`, not `Sync`: each frame makes
/// its GL context current on the calling thread and releases it after, so
/// the renderer may move between threads but draws on one at a time.
#[derive(Debug)]
pub struct Renderer {
    raw: *mut RawRenderer,
    width: u32,
    height: u32,
    /// The model it was made for (its scene is sized for that model's geoms).
    model: *const mujoco::ffi::mjModel,
    nbody: usize,
    _not_sync: PhantomData<std::cell::Cell<()>>,
}

// SAFETY: the C handle is used by one thread at a time (`&mut self`), and
// every call makes the context current and releases it before returning.
unsafe impl Send for Renderer {}

impl Renderer {
    /// A renderer of `width` x `height` frames for `model`; the frame must
    /// fit the model's offscreen buffer (`visual/global offwidth,
    /// offheight`, 640 x 480 unless the model says otherwise).
    pub fn new(model: &mujoco::Model, width: u32, height: u32) -> Result<Self> {
        let mut raw = std::ptr::null_mut();
        let mut err = [0 as c_char; 512];
        let (w, h) = (
            c_int::try_from(width).map_err(|_| Error::Context("width too large".into()))?,
            c_int::try_from(height).map_err(|_| Error::Context("height too large".into()))?,
        );
        // SAFETY: a live model; err is a writable buffer of the given length.
        let rc = unsafe { crl_renderer_new(model.as_ptr(), w, h, &mut raw, err.as_mut_ptr(), err.len() as c_int) };
        if rc != 0 || raw.is_null() {
            // SAFETY: the C side writes a NUL-terminated message (snprintf) or leaves zeros.
            let msg = unsafe { CStr::from_ptr(err.as_ptr()) }.to_string_lossy().into_owned();
            return Err(Error::Context(msg));
        }
        Ok(Renderer { raw, width, height, model: model.as_ptr(), nbody: model.nbody(), _not_sync: PhantomData })
    }

    /// The frame of `sim`'s current state seen from `camera`.
    pub fn render(&mut self, sim: &mujoco::Simulation, camera: &Camera) -> Result<Frame> {
        let model = sim.model();
        if model.as_ptr() != self.model || model.nbody() != self.nbody {
            return Err(Error::OtherModel { made: self.nbody, got: model.nbody() });
        }
        let (id, lookat, distance, azimuth, elevation) = match camera {
            Camera::Named(name) => {
                let id = model.id(mujoco::ObjKind::Camera, name)?;
                (id as c_int, [0.0; 3], 0.0, 0.0, 0.0)
            }
            Camera::Free { lookat, distance, azimuth, elevation } => (-1, *lookat, *distance, *azimuth, *elevation),
        };
        let mut rgb = vec![0u8; self.width as usize * self.height as usize * 3];
        // SAFETY: the renderer was made for a model of this shape (checked
        // above); model and data are live; rgb holds width*height*3 bytes.
        let rc = unsafe {
            crl_renderer_render(
                self.raw,
                model.as_ptr(),
                sim.data_ptr(),
                id,
                lookat.as_ptr(),
                distance,
                azimuth,
                elevation,
                rgb.as_mut_ptr(),
            )
        };
        if rc != 0 {
            return Err(Error::Render);
        }
        Ok(Frame { width: self.width, height: self.height, rgb })
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        // SAFETY: made by crl_renderer_new, freed once.
        unsafe { crl_renderer_free(self.raw) };
    }
}

/// A frame size written `WIDTHxHEIGHT` (`640x480`), as the commands and the
/// sim node's `camera_size` take it.
pub fn parse_size(text: &str) -> Result<(u32, u32)> {
    text.split_once('x')
        .and_then(|(w, h)| Some((w.parse::<u32>().ok()?, h.parse::<u32>().ok()?)))
        .ok_or_else(|| Error::Size(format!("{text}: expected WIDTHxHEIGHT, e.g. 640x480")))
}

/// `frame` as an 8-bit RGB PNG, into `out`.
fn png_into(frame: &Frame, out: impl Write) -> Result<()> {
    let mut enc = png::Encoder::new(out, frame.width, frame.height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Fast);
    let mut w = enc.write_header()?;
    w.write_image_data(&frame.rgb)?;
    w.finish()?;
    Ok(())
}

/// `frame` as the bytes of an 8-bit RGB PNG (a `sensor_msgs/CompressedImage`'s `data`).
pub fn encode_png(frame: &Frame) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    png_into(frame, &mut out)?;
    Ok(out)
}

/// Writes `frame` as an 8-bit RGB PNG file.
pub fn write_png(frame: &Frame, path: &Path) -> Result<()> {
    let file = std::fs::File::create(path).map_err(|e| Error::Io { what: path.display().to_string(), source: e })?;
    png_into(frame, std::io::BufWriter::new(file))
}

/// A video being written by `ffmpeg` from raw frames on its stdin.
#[derive(Debug)]
pub struct Video {
    child: Child,
    path: PathBuf,
    width: u32,
    height: u32,
    frames: u64,
}

impl Video {
    /// Starts `ffmpeg` writing `path` (H.264 in MP4, `yuv420p`) at `fps`
    /// frames per second. Width and height must be even (yuv420p).
    pub fn create(path: &Path, width: u32, height: u32, fps: f64) -> Result<Self> {
        if width % 2 == 1 || height % 2 == 1 {
            return Err(Error::Ffmpeg(format!("{width}x{height}: H.264 in yuv420p needs an even width and height")));
        }
        let child = Command::new("ffmpeg")
            .args(["-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s"])
            .arg(format!("{width}x{height}"))
            .arg("-r")
            .arg(format!("{fps}"))
            .args(["-i", "-", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-movflags", "+faststart"])
            .arg(path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                Error::Ffmpeg(format!("cannot start ffmpeg ({e}); install it (`apt-get install ffmpeg`, scripts/setup.sh does) or write PNG frames instead"))
            })?;
        Ok(Video { child, path: path.to_path_buf(), width, height, frames: 0 })
    }

    /// Appends a frame (of the size the video was made with).
    pub fn push(&mut self, frame: &Frame) -> Result<()> {
        if (frame.width, frame.height) != (self.width, self.height) {
            return Err(Error::Ffmpeg(format!(
                "frame {}x{} in a {}x{} video",
                frame.width, frame.height, self.width, self.height
            )));
        }
        let stdin = self.child.stdin.as_mut().ok_or_else(|| Error::Ffmpeg("stdin closed".into()))?;
        stdin.write_all(&frame.rgb).map_err(|e| Error::Io { what: "writing a frame to ffmpeg".into(), source: e })?;
        self.frames += 1;
        Ok(())
    }

    /// Ends the stream and waits for ffmpeg; the frames written.
    pub fn finish(mut self) -> Result<u64> {
        drop(self.child.stdin.take());
        let out =
            self.child.wait_with_output().map_err(|e| Error::Io { what: "waiting for ffmpeg".into(), source: e })?;
        if !out.status.success() {
            return Err(Error::Ffmpeg(format!(
                "writing {} failed ({}): {}",
                self.path.display(),
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            )));
        }
        Ok(self.frames)
    }
}

/// What `ffprobe` (installed with ffmpeg) reads in a video's first video
/// stream: width, height and the frames it decodes.
pub fn probe(path: &Path) -> Result<(u32, u32, u64)> {
    let out = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args(["-show_entries", "stream=width,height,nb_read_frames", "-of", "csv=p=0"])
        .arg(path)
        .output()
        .map_err(|e| Error::Ffmpeg(format!("cannot start ffprobe ({e})")))?;
    let text = String::from_utf8_lossy(&out.stdout);
    let fields: Vec<&str> = text.trim().split(',').collect();
    match fields.as_slice() {
        [w, h, n] => match (w.parse(), h.parse(), n.parse()) {
            (Ok(w), Ok(h), Ok(n)) => Ok((w, h, n)),
            _ => Err(Error::Ffmpeg(format!("ffprobe {}: {text}", path.display()))),
        },
        _ => Err(Error::Ffmpeg(format!(
            "ffprobe {}: {} {}",
            path.display(),
            text.trim(),
            String::from_utf8_lossy(&out.stderr).trim()
        ))),
    }
}

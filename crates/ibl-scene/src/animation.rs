//! Animations: the `[animation]` table of a scene file — a frame count, a frame rate, and
//! tracks of keyed values (camera `from`/`to`/`fov_y`, the environment's `rotate_y`, `rotate`
//! and `scale`, objects' `translate`/`rotate`/`scale`), interpolated linearly between keys.
//!
//! A frame is evaluated into the scene *description*: the keyed values replace the file's own
//! values before the scene is built, so frame K of an animation is exactly the still scene
//! whose file states frame K's values (same floats, same build, same image bits).
//!
//! ```toml
//! [animation]
//! frames = 36          # frames 0..36
//! fps = 12
//! [[animation.track]]
//! target = "environment.rotate_y"
//! frames = [0, 36]     # key frames, increasing
//! values = [0.0, 360.0]
//! ```

use anyhow::{Context, Result, bail};
use serde::Deserialize;
use std::path::Path;

/// `[animation]` as written.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
pub(crate) struct AnimationSpec {
    frames: u32,
    fps: Option<f32>,
    #[serde(default)]
    track: Vec<TrackSpec>,
}

#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct TrackSpec {
    target: String,
    frames: Vec<u32>,
    values: Vec<KeyValue>,
}

/// A keyed value: a number (angles, field of view, scales) or a vector (positions,
/// rotations, per-axis scales).
#[derive(Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(untagged)]
pub enum KeyValue {
    /// One number.
    Scalar(f32),
    /// Three numbers.
    Vector([f32; 3]),
}

/// What a track animates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// `camera.from`.
    CameraFrom,
    /// `camera.to`.
    CameraTo,
    /// `camera.fov_y`.
    CameraFovY,
    /// `environment.rotate_y`.
    EnvironmentRotateY,
    /// `environment.rotate`.
    EnvironmentRotate,
    /// `environment.scale`.
    EnvironmentScale,
    /// `object.N.translate` (N counts from 1, as the file's objects are named in errors).
    ObjectTranslate(usize),
    /// `object.N.rotate`.
    ObjectRotate(usize),
    /// `object.N.scale` (a number or per axis).
    ObjectScale(usize),
}

impl Target {
    fn parse(s: &str) -> Result<Target> {
        Ok(match s {
            "camera.from" => Target::CameraFrom,
            "camera.to" => Target::CameraTo,
            "camera.fov_y" => Target::CameraFovY,
            "environment.rotate_y" => Target::EnvironmentRotateY,
            "environment.rotate" => Target::EnvironmentRotate,
            "environment.scale" => Target::EnvironmentScale,
            _ => {
                let parts: Vec<&str> = s.split('.').collect();
                let index = match parts[..] {
                    ["object", n, _] => n.parse::<usize>().ok().filter(|&n| n >= 1),
                    _ => None,
                };
                match (index, parts.get(2)) {
                    (Some(n), Some(&"translate")) => Target::ObjectTranslate(n),
                    (Some(n), Some(&"rotate")) => Target::ObjectRotate(n),
                    (Some(n), Some(&"scale")) => Target::ObjectScale(n),
                    _ => bail!(
                        "unknown target `{s}` (expected camera.from, camera.to, camera.fov_y, environment.rotate_y, environment.rotate, environment.scale, or object.N.translate|rotate|scale with N from 1)"
                    ),
                }
            }
        })
    }

    /// Whether a value of this kind fits the target.
    fn accepts(&self, v: &KeyValue) -> bool {
        match self {
            Target::CameraFovY | Target::EnvironmentRotateY | Target::EnvironmentScale => {
                matches!(v, KeyValue::Scalar(_))
            }
            Target::ObjectScale(_) => true,
            _ => matches!(v, KeyValue::Vector(_)),
        }
    }
}

/// One animated value: its target and its keys (frame, value), frames strictly increasing.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// What it animates.
    pub target: Target,
    keys: Vec<(u32, KeyValue)>,
}

impl Track {
    /// The value at `frame`: the first key's before it, the last key's after it, and the
    /// linear interpolation between the two keys around it (computed in f64 from the keys'
    /// f32s, rounded once to f32; exactly a key's value at its own frame).
    pub fn at(&self, frame: u32) -> KeyValue {
        let i = self.keys.partition_point(|&(f, _)| f <= frame);
        if i == 0 {
            return self.keys[0].1;
        }
        let (fa, va) = self.keys[i - 1];
        if fa == frame || i == self.keys.len() {
            return va;
        }
        let (fb, vb) = self.keys[i];
        let t = f64::from(frame - fa) / f64::from(fb - fa);
        let lerp = |a: f32, b: f32| (f64::from(a) + (f64::from(b) - f64::from(a)) * t) as f32;
        match (va, vb) {
            (KeyValue::Scalar(a), KeyValue::Scalar(b)) => KeyValue::Scalar(lerp(a, b)),
            (a, b) => {
                let (a, b) = (a.as_vector(), b.as_vector());
                KeyValue::Vector(std::array::from_fn(|c| lerp(a[c], b[c])))
            }
        }
    }
}

impl KeyValue {
    /// As three numbers (a scalar scale is uniform).
    pub fn as_vector(&self) -> [f32; 3] {
        match *self {
            KeyValue::Scalar(s) => [s; 3],
            KeyValue::Vector(v) => v,
        }
    }

    fn is_finite(&self) -> bool {
        self.as_vector().iter().all(|x| x.is_finite())
    }
}

/// A scene file's animation, checked.
#[derive(Clone, Debug, PartialEq)]
pub struct Animation {
    /// Frames 0..frames.
    pub frames: u32,
    /// Frames per second (metadata for players; 24 unless given).
    pub fps: f32,
    /// The animated values.
    pub tracks: Vec<Track>,
}

impl Animation {
    /// Checks a parsed `[animation]` (the message names the track and key at fault).
    pub(crate) fn from_spec(spec: AnimationSpec) -> Result<Animation> {
        if spec.frames == 0 {
            bail!("[animation] frames must be at least 1");
        }
        let fps = spec.fps.unwrap_or(24.0);
        if !(fps.is_finite() && fps > 0.0) {
            bail!("[animation] fps = {fps} must be positive");
        }
        let mut tracks: Vec<Track> = Vec::new();
        for (i, t) in spec.track.into_iter().enumerate() {
            let track = Self::track(&t).with_context(|| format!("[animation] track {}", i + 1))?;
            if tracks.iter().any(|o| o.target == track.target) {
                bail!(
                    "[animation] track {}: `{}` is animated by an earlier track too",
                    i + 1,
                    t.target
                );
            }
            tracks.push(track);
        }
        Ok(Animation {
            frames: spec.frames,
            fps,
            tracks,
        })
    }

    fn track(t: &TrackSpec) -> Result<Track> {
        let target = Target::parse(&t.target)?;
        if t.frames.is_empty() || t.frames.len() != t.values.len() {
            bail!(
                "`{}` needs as many values as key frames, at least one ({} frames, {} values)",
                t.target,
                t.frames.len(),
                t.values.len()
            );
        }
        if let Some(w) = t.frames.windows(2).find(|w| w[0] >= w[1]) {
            bail!(
                "`{}`: key frames must increase ({} then {})",
                t.target,
                w[0],
                w[1]
            );
        }
        for (f, v) in t.frames.iter().zip(&t.values) {
            if !target.accepts(v) {
                bail!("`{}` at frame {f}: {v:?} is not a value it takes", t.target);
            }
            if !v.is_finite() {
                bail!("`{}` at frame {f}: values must be finite", t.target);
            }
        }
        Ok(Track {
            target,
            keys: t
                .frames
                .iter()
                .copied()
                .zip(t.values.iter().copied())
                .collect(),
        })
    }

    /// Every track's value at `frame`; fails for a frame outside `0..frames`.
    pub fn at(&self, frame: u32) -> Result<Vec<(Target, KeyValue)>> {
        if frame >= self.frames {
            bail!(
                "frame {frame} is outside the animation's frames 0..{}",
                self.frames
            );
        }
        Ok(self
            .tracks
            .iter()
            .map(|t| (t.target, t.at(frame)))
            .collect())
    }

    /// The `[animation]` of the `.toml` scene file at `path` (`None` when it has none, or
    /// for model files), checked; the rest of the file is checked when the scene is loaded.
    pub fn of_file(path: &Path) -> Result<Option<Animation>> {
        #[derive(Deserialize)]
        struct Only {
            animation: Option<AnimationSpec>,
        }
        let is_toml = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
        if !is_toml {
            return Ok(None);
        }
        let bytes = crate::input_file::read(path).context("cannot read scene file")?;
        let text = String::from_utf8(bytes)
            .map_err(|_| anyhow::anyhow!("{}: a scene file must be UTF-8 text", path.display()))?;
        let only: Only = toml::from_str(&text)
            .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.to_string().trim_end()))?;
        only.animation
            .map(Animation::from_spec)
            .transpose()
            .with_context(|| path.display().to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track(target: &str, frames: Vec<u32>, values: Vec<KeyValue>) -> Result<Track> {
        Animation::track(&TrackSpec {
            target: target.into(),
            frames,
            values,
        })
    }

    #[test]
    fn keys_interpolate_linearly_and_hold_outside() {
        use KeyValue::*;
        let t = track(
            "environment.rotate_y",
            vec![2, 10, 14],
            vec![Scalar(0.0), Scalar(360.0), Scalar(300.0)],
        )
        .unwrap();
        assert_eq!(t.at(0), Scalar(0.0));
        assert_eq!(t.at(2), Scalar(0.0));
        assert_eq!(t.at(4), Scalar(90.0));
        assert_eq!(t.at(10), Scalar(360.0));
        assert_eq!(t.at(11), Scalar(345.0));
        assert_eq!(t.at(14), Scalar(300.0));
        assert_eq!(t.at(99), Scalar(300.0));
        // A third of the way: the f32 nearest to the exact value.
        let t = track("camera.fov_y", vec![0, 3], vec![Scalar(10.0), Scalar(11.0)]).unwrap();
        assert_eq!(t.at(1), Scalar((10.0f64 + 1.0 / 3.0) as f32));
        let t = track(
            "object.2.scale",
            vec![0, 4],
            vec![Scalar(1.0), Vector([2.0, 3.0, 5.0])],
        )
        .unwrap();
        assert_eq!(t.at(1), Vector([1.25, 1.5, 2.0]));
        assert_eq!(t.target, Target::ObjectScale(2));
    }

    #[test]
    fn bad_tracks_are_refused_by_name() {
        use KeyValue::*;
        let err = |t: Result<Track>| format!("{:#}", t.unwrap_err());
        let e = err(track("camera.zoom", vec![0], vec![Scalar(1.0)]));
        assert!(e.contains("unknown target `camera.zoom`"), "{e}");
        let e = err(track("object.0.rotate", vec![0], vec![Vector([0.0; 3])]));
        assert!(e.contains("unknown target"), "{e}");
        let e = err(track("camera.from", vec![0], vec![Scalar(1.0)]));
        assert!(e.contains("not a value it takes"), "{e}");
        let e = err(track(
            "camera.fov_y",
            vec![3, 3],
            vec![Scalar(1.0), Scalar(2.0)],
        ));
        assert!(e.contains("must increase (3 then 3)"), "{e}");
        let e = err(track("camera.fov_y", vec![0, 1], vec![Scalar(1.0)]));
        assert!(e.contains("as many values"), "{e}");
        let e = err(track("camera.fov_y", vec![0], vec![Scalar(f32::NAN)]));
        assert!(e.contains("finite"), "{e}");
        let a = Animation::from_spec(AnimationSpec {
            frames: 4,
            fps: None,
            track: vec![],
        })
        .unwrap();
        assert_eq!(a.fps, 24.0);
        assert!(format!("{:#}", a.at(4).unwrap_err()).contains("frames 0..4"));
    }
}

//! The benchmark scenes: built-in scenes (the demo's posts and spinning box, a fast shaking
//! pan, procedural textures, camera translation, rotation,
//! acceleration, vibration, a mostly static view with one moving object) and, when the shared
//! data set is present, a real photograph under a shaking, rolling camera.
use std::path::{Path, PathBuf};

use super::SuiteError;
use crate::sim::builtin;

/// A scene spec and the folder its relative paths are relative to.
#[derive(Clone, Debug)]
pub struct BenchScene {
    pub name: String,
    pub spec: String,
    pub base_dir: PathBuf,
}

/// Built-in scenes in the full benchmark; `quick` keeps the first two, whose RS images are
/// far off (a fast pan past vertical posts with a spinning box, a fast shaking pan), so even
/// at 160 px every method has something to correct.
const BUILTIN: [&str; 7] = [
    "demo",
    "fast-pan",
    "translate",
    "rotate",
    "accelerate",
    "oscillate",
    "static-mostly",
];

/// The photograph the textured scene uses, from `textures/`.
pub const TEXTURE_FILE: &str = "astronaut.png";

/// The scenes: built-ins, plus `photo` (`textures/astronaut.png`) when `textures` holds it.
pub fn benchmark_scenes(textures: Option<&Path>, quick: bool) -> Vec<BenchScene> {
    let names = if quick { &BUILTIN[..2] } else { &BUILTIN[..] };
    let mut out: Vec<BenchScene> = names
        .iter()
        .map(|&name| BenchScene {
            name: name.to_string(),
            spec: builtin::spec(name)
                .expect("benchmark scenes are built-in")
                .to_string(),
            base_dir: PathBuf::new(),
        })
        .collect();
    if let Some(dir) = textures.filter(|d| d.join(TEXTURE_FILE).is_file()) {
        out.push(photo_scene(dir));
    }
    out
}

/// The scenes of `scenes` named in `names` (surrounding blanks ignored), in benchmark order;
/// all of them when `names` is empty. A name that is none of them is an error listing them.
pub fn select_scenes(
    mut scenes: Vec<BenchScene>,
    names: &[String],
) -> Result<Vec<BenchScene>, SuiteError> {
    if names.is_empty() {
        return Ok(scenes);
    }
    for name in names {
        if !scenes.iter().any(|s| s.name == name.trim()) {
            return Err(SuiteError::UnknownScene {
                name: name.clone(),
                have: scenes.iter().map(|s| s.name.clone()).collect(),
            });
        }
    }
    scenes.retain(|s| names.iter().any(|n| n.trim() == s.name));
    Ok(scenes)
}

/// A 512² photograph stretched over the frame (0.6 texels per pixel, mirrored beyond its
/// edges), seen by a camera that pans, shakes and rolls: real image statistics instead of
/// procedural noise.
fn photo_scene(dir: &Path) -> BenchScene {
    let spec = format!(
        r#"name = "photo"
width = 970
height = 625
seed = 3

[background]
texture = {{ kind = "image", path = "{TEXTURE_FILE}" }}
texels_per_px = 0.6
[background.motion]
tx = {{ velocity = 250 }}
ty = {{ profile = "oscillating", amplitude = 10, freq_hz = 6 }}
rotation = {{ profile = "oscillating", amplitude = 0.01, freq_hz = 4 }}
"#
    );
    BenchScene {
        name: "photo".into(),
        spec,
        base_dir: dir.to_path_buf(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenes_are_selected_by_name_in_benchmark_order() {
        let all = benchmark_scenes(None, false);
        assert_eq!(select_scenes(all.clone(), &[]).unwrap().len(), all.len());
        let names = [" static-mostly".to_string(), "demo".to_string()];
        let picked: Vec<String> = select_scenes(all.clone(), &names)
            .unwrap()
            .into_iter()
            .map(|s| s.name)
            .collect();
        assert_eq!(picked, ["demo", "static-mostly"]);
        let e = select_scenes(all, &["photo".to_string()]).unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with("scene \"photo\": not a benchmark scene (have demo, fast-pan,"),
            "{text}"
        );
    }
}

//! Built-in scenes, by name. Each is a TOML spec compiled into the binary (`src/sim/scenes/`),
//! built by the same parser as a user's spec file, so every built-in is also an example of the
//! format. Built-ins use only procedural textures: they need no files.
use super::scene::Scene;
use super::spec::{parse_scene, BuildOptions, SpecError};

/// (name, spec) of every built-in scene.
pub const SCENES: [(&str, &str); 13] = [
    ("translate", include_str!("scenes/translate.toml")),
    ("rotate", include_str!("scenes/rotate.toml")),
    ("zoom", include_str!("scenes/zoom.toml")),
    ("perspective", include_str!("scenes/perspective.toml")),
    ("accelerate", include_str!("scenes/accelerate.toml")),
    ("oscillate", include_str!("scenes/oscillate.toml")),
    ("jerky", include_str!("scenes/jerky.toml")),
    ("objects", include_str!("scenes/objects.toml")),
    ("illumination", include_str!("scenes/illumination.toml")),
    ("static-mostly", include_str!("scenes/static-mostly.toml")),
    ("demo", include_str!("scenes/demo.toml")),
    ("fast-pan", include_str!("scenes/fast-pan.toml")),
    ("calib-board", include_str!("scenes/calib-board.toml")),
];

/// The names, in order.
pub fn names() -> impl Iterator<Item = &'static str> {
    SCENES.iter().map(|(n, _)| *n)
}

/// The spec text of a built-in scene.
pub fn spec(name: &str) -> Option<&'static str> {
    SCENES.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
}

/// Builds a built-in scene (at 970×625 unless `options` gives a size).
pub fn scene(name: &str, options: &BuildOptions) -> Result<Scene, SpecError> {
    let text = spec(name).ok_or_else(|| SpecError {
        source_name: format!("built-in scene {name:?}"),
        key: String::new(),
        reason: format!(
            "no such scene (built-in: {})",
            names().collect::<Vec<_>>().join(", ")
        ),
    })?;
    parse_scene(text, &format!("built-in scene {name}"), options)
}

/// A built-in name or a spec file path: what `--scene` accepts.
pub fn scene_or_file(name_or_path: &str, options: &BuildOptions) -> Result<Scene, SpecError> {
    if spec(name_or_path).is_some() {
        scene(name_or_path, options)
    } else if name_or_path.ends_with(".toml") || std::path::Path::new(name_or_path).exists() {
        super::spec::load_scene(std::path::Path::new(name_or_path), options)
    } else {
        scene(name_or_path, options)
    }
}

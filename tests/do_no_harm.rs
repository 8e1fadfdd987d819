//! Do no harm: no correction method but the `linear` baseline (the paper's constant-velocity
//! strawman, kept to show what FnF is worth) is worse than the RS input (`none`) by more than
//! 0.5 dB on any frame — on every `evshutter bench` scene, and on a sequence simulated from
//! real photographs under hand-held camera motion with a nearer object (parallax), repetitive
//! patterns and texture. (The sequences of `tests/sim_from_frames.rs` are checked there.)
use std::path::Path;

use evshutter::bench::evaluate::{default_cases, evaluate, summarise, summary_table};
use evshutter::bench::suite::scenes::benchmark_scenes;
use evshutter::bench::suite::{run, settings, BenchConfig, Events};
use evshutter::correct::{Denoise, Method, Options};
use evshutter::sim::output::SimSequence;

use crate::common::{
    bound_by_do_no_harm as bound, harmful_frames, run_evshutter, shared_file, HARM_DB,
};

/// Every `evshutter bench` scene at 320 px with both sensors (simulated in one pass: the
/// sensors share the scene's render), every setting of `bench --quick` of the methods the rule
/// binds (and `none`, which the gains are measured against): `linear`'s two searches, which the
/// rule does not bind, were a tenth of this test's time (14.7 of 135 s with the test build).
fn bench_scenes_with(events: &[Events]) {
    let textures = shared_file("textures");
    let scenes = benchmark_scenes(textures.as_deref(), false);
    let work = tempfile::tempdir().unwrap();
    let config = BenchConfig {
        width: 320,
        events: events.to_vec(),
        settings: settings(true)
            .into_iter()
            .filter(|s| s.method == Method::None || bound(s.method))
            .collect(),
        repeats: 1,
        seeds: vec![1],
        denoise: Denoise::OFFLINE_DEFAULT,
        net_weights: None,
    };
    let rows = run(&scenes, &config, work.path(), |_, _, _| {}).unwrap();
    for method in [Method::Integrate, Method::Edi, Method::Warp, Method::Net] {
        assert!(
            rows.iter().any(|r| r.setting.method == method),
            "no {method} rows"
        );
    }
    assert!(rows.len() >= 5 * 7 * events.len(), "{} rows", rows.len());
    for e in events {
        assert!(
            rows.iter().filter(|r| r.events == *e).count() >= 5 * 7,
            "{} events: too few rows",
            e.name()
        );
    }
    let harmful: Vec<String> = rows
        .iter()
        .filter(|r| bound(r.setting.method) && r.gain_db < -HARM_DB)
        .map(|r| {
            format!(
                "{} {} events, {} {}: {:+.2} dB",
                r.scene,
                r.events.name(),
                r.setting.method,
                r.label,
                r.gain_db
            )
        })
        .collect();
    assert!(
        harmful.is_empty(),
        "worse than none by more than {HARM_DB} dB: {harmful:#?}"
    );
}

/// Noisy and clean events in one test: one render of each scene serves both sensors.
#[test]
fn no_method_harms_a_bench_scene_with_noisy_or_clean_events() {
    bench_scenes_with(&[Events::Noisy, Events::Clean]);
}

/// A photograph of blinds (repetitive slats) behind a nearer brick panel, under a hand-held
/// camera: jerky pan and shake, roll and a little zoom; the panel moves more than the
/// background (parallax: it is nearer), so no single motion explains a frame.
fn hand_held_spec(textures: &Path) -> String {
    let tex = |name: &str| textures.join(name).display().to_string();
    format!(
        r#"name = "hand-held-photos"
width = 240
height = 160
seed = 11

[background]
texture = {{ kind = "image", path = "{blinds}" }}
texels_per_px = 1.0
[background.motion]
tx = {{ profile = "jerky", velocity = 80, amplitude = 150, segment_s = 0.03 }}
ty = {{ profile = "jerky", velocity = 0, amplitude = 100, segment_s = 0.04 }}
rotation = {{ profile = "jerky", velocity = 0, amplitude = 0.05, segment_s = 0.05 }}
zoom = {{ profile = "jerky", velocity = 0, amplitude = 0.03, segment_s = 0.06 }}

[[objects]]
name = "panel"
position = [150, 90]
depth = 1
shape = {{ kind = "rect", width = 90, height = 70 }}
texture = {{ kind = "image", path = "{brick}" }}
motion = {{ tx = {{ profile = "jerky", velocity = 140, amplitude = 250, segment_s = 0.03 }}, ty = {{ profile = "jerky", velocity = 0, amplitude = 150, segment_s = 0.04 }} }}
"#,
        blinds = tex("mate_Blinds.jpg"),
        brick = tex("brick.png"),
    )
}

#[test]
fn no_method_harms_a_frame_of_photos_under_hand_held_motion() {
    let Some(textures) = shared_file("textures") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("hand-held.toml");
    std::fs::write(&spec, hand_held_spec(&textures)).unwrap();
    let out = dir.path().join("seq");
    run_evshutter(&[
        "simulate",
        "--scene",
        spec.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "-n",
        "3",
        "--fps",
        "60",
        "--readout-us",
        "12000",
        "--exposure-us",
        "4000",
        "--t-ref",
        "first,middle,last",
        "--events",
        "noisy",
        "--seed",
        "4",
        "--no-fsync",
    ]);
    let seq = SimSequence::open(&out).unwrap();
    let rows = evaluate(&seq, &default_cases(), &Options::default(), |_| {}).unwrap();
    assert_eq!(rows.len(), 3 * 3 * default_cases().len());
    eprintln!("{}", summary_table(&summarise(&rows, &default_cases())));
    let harmful = harmful_frames(&rows);
    assert!(
        harmful.is_empty(),
        "worse than none by more than {HARM_DB} dB: {harmful:#?}"
    );
}

//! Videos from the command line: `crl env render` (the scripted expert into
//! PNG frames) and `crl train --capture-video` (the trained policy into
//! OUT/videos/final.mp4, counted by ffprobe). Offscreen rendering, Mesa's
//! software GL on these machines (crates/render).

mod common;
use common::{crl, text};

fn json_line(o: &std::process::Output) -> serde_json::Value {
    let out = String::from_utf8_lossy(&o.stdout);
    let line = out.lines().rev().find(|l| l.starts_with('{')).unwrap_or_else(|| panic!("no JSON line: {}", text(o)));
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}"))
}

#[test]
fn env_render_writes_a_frame_per_state_of_the_scripted_experts_episode() {
    let dir = tempfile::tempdir().expect("tmp");
    let frames = dir.path().join("frames");
    let o = crl()
        .args(["env", "render", "--task", "reach", "--size", "96x72", "--camera", "topview", "--out"])
        .arg(&frames)
        .output()
        .expect("crl");
    assert!(o.status.success(), "{}", text(&o));
    let r = json_line(&o);
    // The first state, then one per step of the 500-step episode.
    assert_eq!(r["frames"], 501, "{r}");
    assert_eq!(std::fs::read_dir(&frames).expect("frames").count(), 501);
    assert!(r["first_success_step"][0].as_u64().is_some_and(|s| s > 0 && s < 500), "the expert reaches: {r}");
    assert_eq!(r["policy"], "scripted");
}

#[test]
fn train_capture_video_renders_the_final_policy_next_to_the_results() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("run");
    let o = crl()
        .args([
            "train",
            "--task",
            "reach",
            "--algo",
            "sac",
            "--steps",
            "1000",
            "--eval-every",
            "1000",
            "--eval-episodes",
            "1",
        ])
        .args(["--capture-video", "--video-size", "96x72", "--out"])
        .arg(&out)
        .output()
        .expect("crl");
    assert!(o.status.success(), "{}", text(&o));
    let r = json_line(&o);
    assert_eq!(r["frames"], 501, "{r}");
    assert!(r["policy"].as_str().is_some_and(|p| p.ends_with("policy.safetensors")), "{r}");
    let mp4 = out.join("videos/final.mp4");
    assert_eq!(render::probe(&mp4).expect("ffprobe"), (96, 72, 501));
}

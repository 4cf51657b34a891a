//! Videos from the command line: `crl env render` (the scripted expert into
//! PNG frames) and `crl train --capture-video` (every periodic evaluation's
//! first episode into OUT/videos/eval_<steps>.mp4, the trained policy into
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

fn train(out: &std::path::Path, video: bool) -> std::process::Output {
    let mut c = crl();
    c.args([
        "train",
        "--task",
        "reach",
        "--algo",
        "sac",
        "--steps",
        "1500",
        "--eval-every",
        "500",
        "--eval-episodes",
        "1",
    ]);
    if video {
        c.args(["--capture-video", "--video-size", "96x72"]);
    }
    let o = c.arg("--out").arg(out).output().expect("crl");
    assert!(o.status.success(), "{}", text(&o));
    o
}

#[test]
fn train_capture_video_renders_each_evaluation_and_the_final_policy_and_changes_no_result() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("run");
    let o = train(&out, true);
    let r = json_line(&o);
    assert_eq!(r["frames"], 501, "{r}");
    assert!(r["policy"].as_str().is_some_and(|p| p.ends_with("policy.safetensors")), "{r}");
    let videos = out.join("videos");
    assert_eq!(render::probe(&videos.join("final.mp4")).expect("ffprobe"), (96, 72, 501));
    // One video per periodic evaluation (episode ends at 500, 1000, 1500).
    let index = std::fs::read_to_string(videos.join("videos.jsonl")).expect("videos.jsonl");
    let lines: Vec<serde_json::Value> = index.lines().map(|l| serde_json::from_str(l).expect("json line")).collect();
    let steps: Vec<u64> = lines.iter().map(|l| l["global_step"].as_u64().expect("step")).collect();
    assert_eq!(steps, [500, 1000, 1500], "{index}");
    for l in &lines {
        let file = videos.join(l["file"].as_str().expect("file"));
        assert_eq!(render::probe(&file).expect("ffprobe"), (96, 72, 501), "{l}");
        assert_eq!(l["frames"], 501, "{l}");
        // The video's episode is the evaluation's: the same return to the bit
        // (one evaluation episode) and the same success.
        assert_eq!(l["return"].as_f64(), l["eval/mean_return"].as_f64(), "{l}");
        let video_success = !l["first_success_step"].is_null();
        assert_eq!(video_success, l["eval/success_rate"].as_f64() == Some(1.0), "{l}");
    }
    assert_eq!(
        lines[0]["file"].as_str(),
        Some("eval_000000500.mp4"),
        "named by the evaluation's env steps, zero-padded so they sort"
    );
    // The videos play on an env of their own: the same training without them.
    let plain = dir.path().join("plain");
    train(&plain, false);
    let policy = |d: &std::path::Path| std::fs::read(d.join("policy.safetensors")).expect("policy");
    assert!(policy(&out) == policy(&plain), "the videos changed the trained policy");
    let evals = |d: &std::path::Path| -> Vec<String> {
        let m = std::fs::read_to_string(d.join("metrics.jsonl")).expect("metrics");
        m.lines().filter(|l| l.contains("eval/success_rate")).map(String::from).collect()
    };
    assert_eq!(evals(&out), evals(&plain));
    assert!(!plain.join("videos").exists());
}

//! Scripted-policy success over 50 Meta-World goals, ours vs Python Meta-World
//! 3.1.1 on the same goals (MT1(task, seed=0).train_tasks[:50]). The issue asks
//! for agreement within 5 percentage points per task.

use crl_tests::{floats, run_python};

const GOALS: usize = 50;
const MAX_GAP: f64 = 0.05;

fn success_rates(task: &str) -> (f64, f64) {
    let text = run_python("mw_oracle.py", &["scripted", task, "--n", &GOALS.to_string()]).expect("oracle");
    let py: serde_json::Value = serde_json::from_str(&text).expect("json");
    let episodes = py["episodes"].as_array().expect("episodes");
    assert_eq!(episodes.len(), GOALS);
    let mut env = metaworld::make(task).expect("make");
    let policy = metaworld::policies::scripted(task).expect("policy");
    let mut ours = 0usize;
    for ep in episodes {
        env.set_goal(&floats(&ep["rand_vec"])).expect("goal");
        let mut obs = env.reset().expect("reset");
        loop {
            let step = env.step(&policy.act(&obs)).expect("step");
            if step.info.success {
                ours += 1;
                break;
            }
            if step.truncated {
                break;
            }
            obs = step.obs;
        }
    }
    (ours as f64 / GOALS as f64, py["success_rate"].as_f64().expect("rate"))
}

fn check(task: &str) {
    let (ours, py) = success_rates(task);
    eprintln!("{task}: scripted success ours {:.0}%, python {:.0}%", 100.0 * ours, 100.0 * py);
    assert!(
        (ours - py).abs() <= MAX_GAP + 1e-12,
        "{task}: scripted success {:.0}% vs Python's {:.0}% (allowed gap {:.0} points)",
        100.0 * ours,
        100.0 * py,
        100.0 * MAX_GAP
    );
}

macro_rules! scripted_tests {
    ($($name:ident => $task:literal),* $(,)?) => {
        $(#[test] fn $name() { check($task); })*
    };
}

scripted_tests! {
    faucet_open => "faucet-open",
    faucet_close => "faucet-close",
    door_close => "door-close",
    door_open => "door-open",
    door_unlock => "door-unlock",
    handle_press => "handle-press",
    handle_press_side => "handle-press-side",
    handle_pull => "handle-pull",
    handle_pull_side => "handle-pull-side",
    push => "push",
    sweep => "sweep",
    sweep_into => "sweep-into",
    push_wall => "push-wall",
    button_press_topdown => "button-press-topdown",
    window_open => "window-open",
    button_press_wall => "button-press-wall",
    button_press => "button-press",
    button_press_topdown_wall => "button-press-topdown-wall",
    plate_slide => "plate-slide",
    plate_slide_back => "plate-slide-back",
    plate_slide_back_side => "plate-slide-back-side",
    plate_slide_side => "plate-slide-side",
    push_back => "push-back",
    window_close => "window-close",
}

//! Behaviour of the environment that does not need the Python oracle: bad
//! input, determinism, truncation, goal handling.
use metaworld::{Error, SawyerEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn env(task: &str) -> SawyerEnv {
    let mut env = metaworld::make(task).expect("assets missing? run scripts/setup.sh");
    env.sample_goal(&mut ChaCha8Rng::seed_from_u64(7));
    env
}

#[test]
fn unknown_task_lists_the_known_ones() {
    let err = metaworld::make("push-the-moon").unwrap_err();
    let text = err.to_string();
    assert!(text.starts_with("unknown task \"push-the-moon\"; known tasks: "), "{text}");
    for name in metaworld::task_names() {
        assert!(text.contains(name), "{name} missing from: {text}");
    }
}

#[test]
fn versioned_names_are_accepted() {
    assert_eq!(metaworld::make("push-v2").expect("v2").name(), "push");
    assert_eq!(metaworld::make("push-v3").expect("v3").name(), "push");
}

#[test]
fn wrong_asset_path_says_how_to_fetch_the_assets() {
    let err =
        metaworld::make_with("push", std::path::Path::new("/nonexistent/assets"), Default::default()).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, Error::MissingAssets { .. }), "{err:?}");
    assert!(text.contains("scripts/setup.sh assets") && text.contains("CRL_METAWORLD_ASSETS"), "{text}");
}

#[test]
fn malformed_model_gives_mujocos_message() {
    let dir = tempfile::tempdir().expect("tmp");
    std::fs::create_dir(dir.path().join("sawyer_xyz")).expect("mkdir");
    std::fs::write(dir.path().join("sawyer_xyz/sawyer_push_v3.xml"), "<mujoco><worldbody><body>").expect("write");
    let err = metaworld::make_with("push", dir.path(), Default::default()).unwrap_err();
    assert!(matches!(err, Error::Mujoco(mujoco::Error::Load { .. })), "{err:?}");
    assert!(err.to_string().contains("MuJoCo could not load"), "{err}");
}

#[test]
fn bad_actions_are_rejected_and_leave_the_state_unchanged() {
    let mut env = env("push");
    env.reset().expect("reset");
    let before = env.state();
    let err = env.step(&[0.0, 0.1, 0.2]).unwrap_err();
    assert_eq!(err.to_string(), "action must have 4 values (dx, dy, dz, gripper), got 3");
    let err = env.step(&[0.0, f64::NAN, 0.0, 0.0]).unwrap_err();
    assert!(matches!(err, Error::NonFiniteAction { index: 1, .. }), "{err:?}");
    let err = env.step(&[0.0, 0.0, 0.0, f64::INFINITY]).unwrap_err();
    assert!(matches!(err, Error::NonFiniteAction { index: 3, .. }), "{err:?}");
    assert_eq!(env.state(), before, "a rejected action changed the state");
    assert_eq!(env.curr_path_length(), 0);
}

#[test]
fn out_of_range_actions_are_clipped_like_meta_world() {
    let (mut a, mut b) = (env("push"), env("push"));
    a.reset().expect("reset");
    b.reset().expect("reset");
    let sa = a.step(&[5.0, -7.0, 1.5, 1.0]).expect("step");
    let sb = b.step(&[1.0, -1.0, 1.0, 1.0]).expect("step");
    assert_eq!(sa.obs, sb.obs);
}

#[test]
fn episodes_truncate_at_500_and_then_need_a_reset() {
    let mut env = env("faucet-open");
    env.reset().expect("reset");
    for t in 1..=500 {
        let s = env.step(&[0.0, 0.0, 0.0, 0.0]).expect("step");
        assert_eq!(s.truncated, t == 500, "step {t}");
    }
    assert!(matches!(env.step(&[0.0; 4]).unwrap_err(), Error::EpisodeOver(500)));
    env.reset().expect("reset");
    assert!(env.step(&[0.0; 4]).is_ok());
}

#[test]
fn step_before_reset_is_an_error() {
    let mut env = env("push");
    assert!(matches!(env.step(&[0.0; 4]).unwrap_err(), Error::NotReset));
}

#[test]
fn same_seed_same_trajectory_and_reset_is_repeatable() {
    let run = || {
        let mut env = env("push");
        let mut obs = vec![env.reset().expect("reset")];
        let policy = metaworld::policies::scripted("push").expect("policy");
        for _ in 0..60 {
            let s = env.step(&policy.act(obs.last().expect("obs"))).expect("step");
            obs.push(s.obs);
        }
        let again = env.reset().expect("reset");
        (obs, again)
    };
    let (a, a_reset) = run();
    let (b, _) = run();
    assert_eq!(a, b, "same seed gave different trajectories");
    assert_eq!(a[0], a_reset, "a second reset differs from the first");
}

#[test]
fn goals_are_validated() {
    let mut env = metaworld::make("push").expect("make");
    let err = env.set_goal(&[0.0, 0.6]).unwrap_err();
    assert!(matches!(err, Error::GoalLength { expected: 6, got: 2, .. }), "{err:?}");
    // Inside the box but puck and goal too close: Meta-World would re-sample forever.
    let err = env.set_goal(&[0.0, 0.7, 0.02, 0.0, 0.8, 0.015]).unwrap_err();
    assert!(err.to_string().contains("at least 0.15"), "{err}");
    let err = env.set_goal(&[0.5, 0.6, 0.02, 0.0, 0.9, 0.015]).unwrap_err();
    assert!(err.to_string().contains("outside"), "{err}");
    assert!(matches!(env.reset().unwrap_err(), Error::BadGoal { .. }), "reset without a goal");
    env.set_goal(&[-0.05, 0.65, 0.02, 0.05, 0.85, 0.015]).expect("valid goal");
}

#[test]
fn sampled_goals_are_valid_and_seeded() {
    let mut env = metaworld::make("push").expect("make");
    let a: Vec<_> = {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        (0..20).map(|_| env.sample_goal(&mut rng)).collect()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for g in &a {
        assert_eq!(&env.sample_goal(&mut rng), g);
        env.set_goal(g).expect("sampled goals pass validation");
    }
}

#[test]
fn hidden_goal_shows_zeros() {
    let config = metaworld::EnvConfig { goal_visible: false, ..Default::default() };
    let mut env = metaworld::make_with("push", &metaworld::assets::assets_dir(), config).expect("make");
    env.sample_goal(&mut ChaCha8Rng::seed_from_u64(1));
    let obs = env.reset().expect("reset");
    assert_eq!(&obs[36..], &[0.0; 3]);
    let s = env.step(&[0.0; 4]).expect("step");
    assert_eq!(&s.obs[36..], &[0.0; 3]);
}

/// Envs of one task made one after another (the first compiles the model,
/// the rest copy the compiled one) play the same episode from the same goal,
/// and a task's goal change stays in its own env.
#[test]
fn envs_made_from_the_compiled_model_play_like_the_first() {
    let play = |env: &mut SawyerEnv| -> Vec<f64> {
        env.reset().expect("reset");
        let mut out = Vec::new();
        for t in 0..40 {
            let a = [0.5 * (t as f64 * 0.3).sin(), 0.4, -0.3, (t % 2) as f64];
            let s = env.step(&a).expect("step");
            out.extend(s.obs.iter().copied());
            out.push(s.reward);
        }
        out
    };
    let mut first = metaworld::make("door-open").expect("assets missing? run scripts/setup.sh");
    let goal = first.sample_goal(&mut ChaCha8Rng::seed_from_u64(7));
    let reference = play(&mut first);
    // Another env's goal, set on its own copy, must not reach the next one.
    let mut other = metaworld::make("door-open").expect("make");
    assert_ne!(other.sample_goal(&mut ChaCha8Rng::seed_from_u64(99)), goal);
    other.reset().expect("reset");
    for _ in 0..3 {
        let mut e = metaworld::make("door-open").expect("make");
        e.set_goal(&goal).expect("goal");
        assert_eq!(play(&mut e), reference);
    }
}

/// The hand's path under a fixed walk of the mocap target (Meta-World's
/// action: at most 1 cm per step and axis, 5 substeps), from the model's start
/// state, with every weld's `eq_data` set to `weld`.
fn hand_path(xml: &str, weld: &[f64; mujoco::NEQDATA]) -> Vec<[f64; 3]> {
    let path = metaworld::assets::model_path(&metaworld::assets::assets_dir(), xml).expect("assets");
    let mut sim = mujoco::Simulation::from_xml(path).expect("model");
    metaworld::env::set_welds(sim.model_mut(), weld);
    sim.forward();
    let hand = sim.model().body_id("hand").expect("hand");
    let mocap = sim.model().body_mocap_id(sim.model().body_id("mocap").expect("mocap")).expect("mocap id");
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut target = [0.0, 0.6, 0.2];
    let mut path = Vec::new();
    for t in 0..300 {
        if t >= 50 {
            for x in &mut target {
                *x += rng.random_range(-0.01..0.01);
            }
        }
        sim.mocap_pos_mut()[3 * mocap..3 * mocap + 3].copy_from_slice(&target);
        sim.mocap_quat_mut()[4 * mocap..4 * mocap + 4].copy_from_slice(&[1.0, 0.0, 1.0, 0.0]);
        sim.ctrl_mut()[..2].copy_from_slice(&[-1.0, 1.0]);
        for _ in 0..5 {
            sim.step();
        }
        path.push(sim.xpos(hand));
    }
    path
}

/// Meta-World v2 (the paper's) wrote the weld's relative pose as the identity
/// quaternion +1 0 0 0 (torquescale implicitly 1); Meta-World 3 writes -1 0 0 0.
/// On this engine the sign changes nothing, bit for bit, so the arm follows the
/// mocap as in v2; Meta-World 3's torquescale 5 (tuned for MuJoCo 3) would not.
#[test]
fn weld_matches_meta_world_v2_on_this_engine() {
    use metaworld::env::MOCAP_WELD;
    let mut v2 = MOCAP_WELD;
    v2[6] = 1.0;
    v2[10] = 1.0;
    let mut mujoco3 = MOCAP_WELD;
    mujoco3[10] = 5.0;
    for xml in ["sawyer_push_wall_v3.xml", "sawyer_plate_slide_sideway.xml"] {
        let ours = hand_path(xml, &MOCAP_WELD);
        assert_eq!(ours, hand_path(xml, &v2), "{xml}: the quaternion's sign changed the hand's path");
        let drift = ours
            .iter()
            .zip(hand_path(xml, &mujoco3))
            .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt())
            .fold(0.0, f64::max);
        assert!(drift > 0.01, "{xml}: torquescale 5 left the path within {drift} m: is eq_data read at all?");
    }
}

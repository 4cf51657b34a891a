//! Frames of a Meta-World task from the offscreen renderer (Mesa's software
//! GL here): a real picture that follows the state, the same picture for the
//! same state, the simulation untouched, clear errors, PNG and MP4 output.
//! No pixel is compared with a stored image (GL implementations differ).

use render::{Camera, Frame, Renderer, Video};

/// Reach with the goal of seed 0, reset.
fn reach() -> (metaworld::SawyerEnv, metaworld::Obs) {
    use rand::SeedableRng;
    let mut env = metaworld::make("reach").expect("reach");
    env.sample_goal(&mut rand_chacha::ChaCha8Rng::seed_from_u64(0));
    let obs = env.reset().expect("reset");
    (env, obs)
}

fn corner() -> Camera {
    Camera::Named("corner".into())
}

/// Mean absolute difference per channel value.
fn diff(a: &Frame, b: &Frame) -> f64 {
    a.rgb.iter().zip(&b.rgb).map(|(x, y)| (f64::from(*x) - f64::from(*y)).abs()).sum::<f64>() / a.rgb.len() as f64
}

fn spread(f: &Frame) -> f64 {
    let mean = f.rgb.iter().map(|&v| f64::from(v)).sum::<f64>() / f.rgb.len() as f64;
    (f.rgb.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / f.rgb.len() as f64).sqrt()
}

#[test]
fn frames_follow_the_state_repeat_for_the_same_state_and_leave_the_simulation_alone() {
    let (mut env, obs) = reach();
    let mut r = Renderer::new(env.core().sim.model(), 320, 240).expect("an offscreen context");
    let qpos = env.core().sim.qpos().to_vec();
    let a = r.render(&env.core().sim, &corner()).expect("frame");
    assert_eq!((a.width, a.height, a.rgb.len()), (320, 240, 320 * 240 * 3));
    assert!(spread(&a) > 10.0, "a scene, not a blank frame: spread {}", spread(&a));
    assert_eq!(env.core().sim.qpos(), &qpos[..], "rendering reads the state only");
    let again = r.render(&env.core().sim, &corner()).expect("frame");
    assert_eq!(a, again, "same state, same camera, same picture");
    // Another camera sees another picture.
    let top = r.render(&env.core().sim, &Camera::Named("topview".into())).expect("frame");
    assert!(diff(&a, &top) > 5.0, "topview vs corner: {}", diff(&a, &top));
    // The scripted expert moves the arm: the picture changes.
    let policy = metaworld::policies::scripted("reach").expect("policy");
    let mut o = obs;
    for _ in 0..40 {
        o = env.step(&policy.act(&o)).expect("step").obs;
    }
    let moved = r.render(&env.core().sim, &corner()).expect("frame");
    assert!(diff(&a, &moved) > 0.2, "the arm moved: {}", diff(&a, &moved));
    let free = Camera::Free { lookat: [0.0, 0.6, 0.2], distance: 1.2, azimuth: 135.0, elevation: -30.0 };
    assert!(spread(&r.render(&env.core().sim, &free).expect("frame")) > 10.0);
}

#[test]
fn bad_requests_are_clear_errors() {
    let env = metaworld::make("reach").expect("reach");
    let model = env.core().sim.model();
    let e = Renderer::new(model, 4000, 4000).expect_err("too large").to_string();
    assert!(e.contains("offscreen buffer 640x480"), "{e}");
    let mut r = Renderer::new(model, 64, 48).expect("renderer");
    let e = r.render(&env.core().sim, &Camera::Named("nope".into())).expect_err("unknown camera").to_string();
    assert!(e.contains("nope"), "{e}");
    let other = metaworld::make("door-open").expect("door-open");
    assert!(matches!(r.render(&other.core().sim, &corner()), Err(render::Error::OtherModel { .. })));
    let dir = tempfile::tempdir().expect("tmp");
    let e = Video::create(&dir.path().join("odd.mp4"), 63, 48, 30.0).expect_err("odd width").to_string();
    assert!(e.contains("even"), "{e}");
    assert_eq!(render::parse_size("320x240").expect("a size"), (320, 240));
    for bad in ["320by240", "x240", "320x", "-1x2"] {
        assert!(render::parse_size(bad).expect_err(bad).to_string().contains("WIDTHxHEIGHT"), "{bad}");
    }
}

#[test]
fn png_and_mp4_files_hold_the_frames() {
    let (mut env, _) = reach();
    let mut r = Renderer::new(env.core().sim.model(), 160, 120).expect("renderer");
    let frame = r.render(&env.core().sim, &corner()).expect("frame");
    let dir = tempfile::tempdir().expect("tmp");
    let png_path = dir.path().join("f.png");
    render::write_png(&frame, &png_path).expect("png");
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png_path).expect("open")));
    let mut reader = decoder.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("png frame");
    assert_eq!((info.width, info.height), (160, 120));
    assert_eq!(&buf[..info.buffer_size()], &frame.rgb[..], "the PNG decodes to the frame");

    let mp4 = dir.path().join("v.mp4");
    let mut video = Video::create(&mp4, 160, 120, 25.0).expect("ffmpeg starts");
    for _ in 0..25 {
        env.step(&[0.5, 0.0, 0.0, 0.0]).expect("step");
        video.push(&r.render(&env.core().sim, &corner()).expect("frame")).expect("push");
    }
    assert_eq!(video.finish().expect("ffmpeg finishes"), 25);
    let bytes = std::fs::read(&mp4).expect("mp4");
    assert!(bytes.len() > 1000 && &bytes[4..8] == b"ftyp", "an MP4 file ({} bytes)", bytes.len());
    // ffprobe (with ffmpeg) decodes the stream and counts its frames.
    assert_eq!(render::probe(&mp4).expect("ffprobe"), (160, 120, 25));
}

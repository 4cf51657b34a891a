//! The sim node's camera (DDS domain 199): `camera:=corner`
//! publishes sensor_msgs/CompressedImage PNG frames of the driver's
//! environment after a reset and every `camera_every`-th step, which decode
//! to the configured size and change as the arm moves; a camera the model
//! lacks is refused at start.

mod common;
use common::{engage_and_reset, recv};
use std::time::Duration;

use crl_msgs::crl_msgs::msg::{Action, Observation};
use crl_msgs::crl_msgs::srv::{Engage_Request, Engage_Response, Reset_Request, Reset_Response};
use crl_msgs::sensor_msgs::msg::CompressedImage;
use transport::runtime::Shutdown;
use transport::{names, qos, Node, RosArgs};

const DOMAIN: u16 = 199;

/// Width, height and RGB bytes of a PNG.
fn decode(data: &[u8]) -> (u32, u32, Vec<u8>) {
    let mut reader = png::Decoder::new(std::io::Cursor::new(data)).read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("a frame");
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

#[test]
fn camera_frames_follow_resets_and_every_nth_step() {
    let shutdown = Shutdown::new();
    let mut node = Node::new("camera_test", &RosArgs::default(), Some(DOMAIN)).expect("node");
    let me = node.fully_qualified_name();
    let reset = node.client::<Reset_Request, Reset_Response>(names::SIM_RESET).expect("client");
    let engage = node.client::<Engage_Request, Engage_Response>(names::SIM_ENGAGE).expect("client");
    let act = node.publisher::<Action>(names::SIM_ACTION, qos::control()).expect("pub");
    let obs = node.subscription::<Observation>(names::SIM_OBSERVATION, qos::control()).expect("sub");
    // Deep enough that best-effort frames wait for the test.
    let frames = node.subscription::<CompressedImage>(names::SIM_CAMERA, qos::sensor_data()).expect("sub");
    std::thread::scope(|s| {
        let _stop = shutdown.trigger_on_drop();
        let sd = shutdown.clone();
        std::env::set_var("ROS_DOMAIN_ID", DOMAIN.to_string());
        let args = RosArgs::parse([
            "--ros-args",
            "-p",
            "task:=reach",
            "-p",
            "camera:=corner",
            "-p",
            "camera_every:=3",
            "-p",
            "camera_size:=64x48",
        ])
        .expect("args");
        let sim = s.spawn(move || sim_node::run(&args, &sd));
        let mut o = engage_and_reset(&node, &engage, &reset, &frames);
        let first = recv(&frames, "the reset's frame", |_| true);
        assert_eq!((first.format.as_str(), first.header.frame_id.as_str()), ("png", "camera_corner"));
        let (w, h, pixels0) = decode(&first.data);
        assert_eq!((w, h, pixels0.len()), (64, 48, 64 * 48 * 3));
        // Six steps straight up: frames after steps 3 and 6.
        for _ in 0..6 {
            let a = Action {
                header: Default::default(),
                episode: o.episode,
                step: o.step,
                action: vec![0.0, 0.0, 1.0, 0.0],
                source: me.clone(),
            };
            act.publish(a).expect("publish");
            let want = o.step + 1;
            loop {
                let got = recv(&obs, "an observation", |_| true);
                if got.step == want {
                    o = got;
                    break;
                }
            }
        }
        let (_, _, pixels3) = decode(&recv(&frames, "the frame of step 3", |_| true).data);
        let (_, _, pixels6) = decode(&recv(&frames, "the frame of step 6", |_| true).data);
        let differ = |a: &[u8], b: &[u8]| a.iter().zip(b).filter(|(x, y)| x != y).count();
        assert!(differ(&pixels0, &pixels6) > 0, "the arm moved up: the picture changed");
        assert!(differ(&pixels3, &pixels6) > 0);
        // No more than those: nothing for steps 1, 2, 4, 5.
        let extra =
            futures::executor::block_on(transport::node::with_timeout(Duration::from_millis(500), frames.recv()));
        assert!(extra.is_none(), "a frame only every 3rd step");
        shutdown.trigger();
        let stats = sim.join().expect("sim thread").expect("sim ran");
        assert_eq!((stats.camera_frames, stats.camera_failures), (3, 0), "{stats:?}");
    });

    // A camera the model does not have: refused at start, with its name.
    let args = RosArgs::parse(["--ros-args", "-p", "camera:=nope"]).expect("args");
    let e = sim_node::run(&args, &Shutdown::new()).expect_err("unknown camera").to_string();
    assert!(e.contains("camera") && e.contains("nope"), "{e}");
}

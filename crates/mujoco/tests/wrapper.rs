//! Tests of the safe wrapper against the real libmujoco.
use mujoco::{Error, Model, ObjKind, Simulation};
use std::io::Write;

const BALL_ON_FLOOR: &str = r#"
<mujoco>
  <option timestep="0.002"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="mocap" mocap="true" pos="0 0 1"/>
    <body name="ball" pos="0 0 0.5">
      <freejoint name="ball_free"/>
      <geom name="ball_geom" type="sphere" size="0.05" mass="1"/>
      <site name="ball_site" pos="0 0 0.05"/>
    </body>
  </worldbody>
</mujoco>
"#;

fn write_xml(text: &str) -> tempfile::NamedTempFile {
    let mut f = tempfile::Builder::new().suffix(".xml").tempfile().expect("tempfile");
    f.write_all(text.as_bytes()).expect("write");
    f
}

#[test]
fn library_is_the_version_the_bindings_were_made_for() {
    assert_eq!(mujoco::version(), 222);
    mujoco::check_version().expect("version");
}

#[test]
fn ball_falls_and_rests_on_the_floor_with_a_contact() {
    let f = write_xml(BALL_ON_FLOOR);
    let mut sim = Simulation::from_xml(f.path()).expect("load");
    let ball = sim.model().body_id("ball").expect("ball");
    let floor = sim.model().geom_id("floor").expect("floor");
    let ball_geom = sim.model().geom_id("ball_geom").expect("geom");
    sim.forward();
    assert!((sim.xpos(ball)[2] - 0.5).abs() < 1e-12);
    for _ in 0..1500 {
        sim.step();
    }
    sim.forward();
    let z = sim.xpos(ball)[2];
    assert!((z - 0.05).abs() < 0.005, "ball should rest on the floor, z = {z}");
    let contacts: Vec<_> = sim.contacts().collect();
    assert!(contacts
        .iter()
        .any(|c| (c.geom1 == floor && c.geom2 == ball_geom) || (c.geom2 == floor && c.geom1 == ball_geom)));
    // The normal force carries the ball's weight (m g = 9.81 N).
    let c = contacts[0];
    let normal = sim.efc_force()[c.efc_address.expect("in efc")];
    assert!(normal > 0.0, "normal force {normal}");
    let site = sim.model().site_id("ball_site").expect("site");
    assert!((sim.site_xpos(site)[2] - z - 0.05).abs() < 1e-9);
}

#[test]
fn mocap_bodies_move_only_when_told_and_reset_restores_them() {
    let f = write_xml(BALL_ON_FLOOR);
    let mut sim = Simulation::from_xml(f.path()).expect("load");
    let mocap_body = sim.model().body_id("mocap").expect("mocap");
    let m = sim.model().body_mocap_id(mocap_body).expect("is mocap");
    assert_eq!(sim.model().body_mocap_id(sim.model().body_id("ball").expect("ball")), None);
    sim.mocap_pos_mut()[3 * m..3 * m + 3].copy_from_slice(&[0.1, 0.2, 0.3]);
    sim.step();
    sim.forward();
    assert_eq!(sim.xpos(mocap_body), [0.1, 0.2, 0.3]);
    sim.reset();
    assert_eq!(&sim.mocap_pos()[3 * m..3 * m + 3], &[0.0, 0.0, 1.0]);
    assert_eq!(sim.time_secs(), 0.0);
}

#[test]
fn model_parameters_can_be_changed_between_steps() {
    let f = write_xml(BALL_ON_FLOOR);
    let mut sim = Simulation::from_xml(f.path()).expect("load");
    let mocap = sim.model().body_id("mocap").expect("mocap");
    sim.model_mut().body_pos_mut()[3 * mocap] = 0.7;
    sim.reset(); // mocap_pos is taken from body_pos on reset
    sim.forward();
    assert_eq!(sim.xpos(mocap)[0], 0.7);
}

#[test]
fn a_copied_model_is_the_compiled_one_bit_for_bit_and_its_own() {
    let f = write_xml(BALL_ON_FLOOR);
    let model = Model::from_xml(f.path()).expect("load");
    let copy = model.try_clone().expect("copy");
    assert!(!copy.buffer_bytes().is_empty());
    assert_eq!(copy.buffer_bytes(), model.buffer_bytes(), "every array copied");
    assert_eq!(Model::from_xml(f.path()).expect("load").buffer_bytes(), copy.buffer_bytes(), "= compiling it again");
    // The copy simulates as the original does, and changing one leaves the other alone.
    let (mut a, mut b) = (Simulation::new(model).expect("data"), Simulation::new(copy).expect("data"));
    let ball = a.model().body_id("ball").expect("ball");
    for _ in 0..600 {
        a.step();
        b.step();
    }
    assert_eq!(a.xpos(ball), b.xpos(ball), "the same trajectory, bit for bit");
    let mocap = b.model().body_id("mocap").expect("mocap");
    b.model_mut().body_pos_mut()[3 * mocap] = 0.7;
    assert_eq!(a.model().body_pos()[3 * mocap], 0.0, "a deep copy");
}

#[test]
fn unknown_names_are_errors_that_name_the_kind() {
    let f = write_xml(BALL_ON_FLOOR);
    let sim = Simulation::from_xml(f.path()).expect("load");
    let err = sim.model().id(ObjKind::Site, "nope").unwrap_err();
    assert_eq!(err.to_string(), "no site named \"nope\" in the model");
}

#[test]
fn malformed_xml_gives_mujocos_own_message() {
    let f = write_xml("<mujoco><worldbody><body name='a'><geom type='sphere'/></body></worldbody>");
    let err = Simulation::from_xml(f.path()).unwrap_err();
    match &err {
        Error::Load { message, .. } => assert!(!message.is_empty(), "MuJoCo gave no text"),
        other => panic!("expected a load error, got {other:?}"),
    }
    assert!(err.to_string().contains("MuJoCo could not load"), "{err}");
}

#[test]
fn missing_file_is_reported() {
    let err = Simulation::from_xml("/definitely/not/here.xml").unwrap_err();
    assert!(matches!(err, Error::MissingFile(_)), "{err:?}");
}

#[test]
fn set_state_checks_lengths() {
    let f = write_xml(BALL_ON_FLOOR);
    let mut sim = Simulation::from_xml(f.path()).expect("load");
    let err = sim.set_state(&[0.0; 3], &[0.0; 6]).unwrap_err();
    assert_eq!(err.to_string(), "qpos: expected 7 values, got 3");
    let mut qpos = sim.qpos().to_vec();
    qpos[2] = 0.3;
    sim.set_state(&qpos, &[0.0; 6]).expect("set");
    assert!((sim.xpos(sim.model().body_id("ball").expect("ball"))[2] - 0.3).abs() < 1e-12);
}

//! Prints a model's bodies with mass and inertia, for comparing MuJoCo versions.
//! usage: cargo run -p mujoco --example model_summary -- MODEL.xml
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).ok_or("usage: model_summary MODEL.xml")?;
    let model = mujoco::Model::from_xml(&path)?;
    // SAFETY: reading arrays of a live model within their documented sizes.
    let m = unsafe { &*model.as_ptr() };
    for b in 0..model.nbody() {
        let (mass, inertia) =
            unsafe { (*m.body_mass.add(b), std::slice::from_raw_parts(m.body_inertia.add(3 * b), 3)) };
        println!("{b} mass {mass:.6} inertia {:.6e} {:.6e} {:.6e}", inertia[0], inertia[1], inertia[2]);
    }
    Ok(())
}

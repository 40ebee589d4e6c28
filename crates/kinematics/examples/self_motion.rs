//! Walks the iiwa through the thesis' joint group 1 (A1–A3) for 2 rad with the flange position held,
//! printing the model, the flange drift and σ_min along the way.
//!
//! `cargo run --release -p selfmotion-kinematics --example self_motion [-- path/to/robot.urdf]`

use selfmotion_kinematics::{Chain, DEFAULT_BASE, DEFAULT_TIP, JointGroups, KinematicsState};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let chain = match std::env::args().nth(1) {
        Some(path) => Chain::from_urdf_file(path, DEFAULT_BASE, DEFAULT_TIP)?,
        None => Chain::iiwa7(),
    };
    println!(
        "robot `{}`: {} joints, {} → {}",
        chain.robot_name(),
        chain.dof(),
        chain.base_link(),
        chain.tip_link()
    );
    println!(
        "{:<6} {:>9} {:>9} {:>10}",
        "joint", "lower°", "upper°", "vel °/s"
    );
    for j in chain.joints() {
        println!(
            "{:<6} {:>9.1} {:>9.1} {:>10.1}",
            j.name,
            j.limits.lower.to_degrees(),
            j.limits.upper.to_degrees(),
            j.limits.velocity.to_degrees()
        );
    }
    let groups = JointGroups::new(chain.dof(), &[&[0, 1, 2]])?;
    let mut state = KinematicsState::new(&chain, groups);
    let mut q: Vec<f64> = vec![0.0; chain.dof()];
    if chain.dof() == 7 {
        q.copy_from_slice(&[0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0]);
    }
    state.update(&chain, &q)?;
    let start = state.flange().translation.vector;
    println!(
        "\nflange at start: ({:.4}, {:.4}, {:.4}) m",
        start.x, start.y, start.z
    );
    println!(
        "{:>7} {:>8} {:>8} {:>8} {:>12} {:>9}",
        "step", "A1°", "A2°", "A3°", "drift mm", "σ_min(J)"
    );
    let dt = 0.001;
    let speed = 0.5; // rad/s along the unit group vector
    let steps = (2.0 / (speed * dt)) as usize;
    for step in 0..=steps {
        if step % (steps / 8) == 0 {
            let drift = (state.flange().translation.vector - start).norm() * 1e3;
            println!(
                "{:>7} {:>8.2} {:>8.2} {:>8.2} {:>12.4} {:>9.4}",
                step,
                q[0].to_degrees(),
                q[1].to_degrees(),
                q[2].to_degrees(),
                drift,
                state.svd().sigma_min()
            );
        }
        // Null-space motion plus a closed-loop position correction (thesis eq. 11–14).
        let v = state
            .group_vectors()
            .get(0)
            .map(|g| g.vector)
            .unwrap_or_default();
        let error = start - state.flange().translation.vector;
        let correction = state
            .position_svd()
            .pseudo_inverse(state.position_jacobian())
            .apply(&(error * 50.0));
        for k in 0..chain.dof() {
            q[k] = chain.joints()[k]
                .limits
                .clamp(q[k] + (v[k] * speed + correction[k]) * dt);
        }
        state.update(&chain, &q)?;
    }
    Ok(())
}

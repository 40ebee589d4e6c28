//! `selfmotion info`: the robot model — joints, limits, groups, the flange at the zero pose.

use std::path::PathBuf;

use selfmotion_kinematics::{Chain, DEFAULT_BASE, DEFAULT_TIP, JointGroups};

/// Print the robot model: joints, limits, groups, flange at the zero pose.
#[derive(clap::Args)]
pub struct Args {
    /// URDF file (default: the embedded iiwa 7).
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// Base link.
    #[arg(long, default_value = DEFAULT_BASE)]
    base: String,
    /// Tip link.
    #[arg(long, default_value = DEFAULT_TIP)]
    tip: String,
}

/// Prints the model.
pub fn run(args: Args) -> Result<(), String> {
    info(args.urdf, &args.base, &args.tip)
}

fn info(urdf: Option<PathBuf>, base: &str, tip: &str) -> Result<(), String> {
    let chain = match &urdf {
        Some(p) => Chain::from_urdf_file(p, base, tip),
        None => Chain::from_urdf_str(selfmotion_kinematics::IIWA7_URDF, base, tip),
    }
    .map_err(|e| e.to_string())?;
    println!(
        "robot `{}` ({}), chain {} → {}, {} joints",
        chain.robot_name(),
        urdf.as_ref()
            .map_or("embedded".into(), |p| p.display().to_string()),
        chain.base_link(),
        chain.tip_link(),
        chain.dof()
    );
    println!(
        "{:<8} {:<11} {:>9} {:>9} {:>10} {:>9}  axis",
        "joint", "type", "lower °", "upper °", "vel °/s", "effort"
    );
    for j in chain.joints() {
        println!(
            "{:<8} {:<11} {:>9.1} {:>9.1} {:>10.1} {:>9.1}  ({:+.0}, {:+.0}, {:+.0})",
            j.name,
            format!("{:?}", j.kind).to_lowercase(),
            j.limits.lower.to_degrees(),
            j.limits.upper.to_degrees(),
            j.limits.velocity.to_degrees(),
            j.limits.effort,
            j.axis.x,
            j.axis.y,
            j.axis.z
        );
    }
    if chain.dof() == 7 {
        let groups = JointGroups::iiwa_thesis();
        println!("\njoint groups (null space of J_p, thesis order):");
        for (i, g) in groups.iter().enumerate() {
            let names: Vec<_> = g.joints().map(|j| chain.joints()[j].name.clone()).collect();
            println!("  {i}: {{{}}}", names.join(", "));
        }
    }
    let flange = chain
        .flange_pose(&vec![0.0; chain.dof()])
        .map_err(|e| e.to_string())?;
    let p = flange.translation.vector;
    let (r, pitch, y) = flange.rotation.euler_angles();
    println!(
        "\nflange `{}` at the zero pose: ({:.4}, {:.4}, {:.4}) m, rpy ({:.1}, {:.1}, {:.1})°",
        chain.tip_link(),
        p.x,
        p.y,
        p.z,
        r.to_degrees(),
        pitch.to_degrees(),
        y.to_degrees()
    );
    Ok(())
}

use selfmotion_kinematics::{Chain, LinkFrames};
use selfmotion_server::core::clearance::Clearance;
use selfmotion_server::core::config::ClearanceConfig;

#[test]
fn scratch() {
    let chain = Chain::iiwa7();
    let mut c = Clearance::new(&chain, &ClearanceConfig::default(), &[]).unwrap();
    let mut frames = LinkFrames::new(&chain);
    println!("pairs {}", c.pair_count());
    for q in [[0.0;7], [0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0], [-14.4f64, 54.1, -18.5, -39.0, -22.9, 4.0, 0.0].map(|d| d.to_radians()), [0.0, 0.0, 0.0, -2.0, 0.0, 2.0, 0.0], [0.0, 1.5, 0.0, -1.5, 0.0, 1.5, 0.0], [0.0,0.0,0.0,2.09,0.0,-2.09,0.0]] {
        chain.link_frames(&q, &mut frames).unwrap();
        let r = c.update(&chain, &frames);
        let p = r.closest.unwrap();
        println!("q {:?}: closest {} {} {:.4} near {}", q, c.body_name(p.a), c.body_name(p.b), p.distance, r.near().len());
        for n in r.near() { println!("   {} {} {:.4}", c.body_name(n.a), c.body_name(n.b), n.distance); }
    }
}

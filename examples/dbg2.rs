use mobipulator::control::{ShapePolicy, AlphaPolicy};
use mobipulator::model::Pose2;
use mobipulator::scenario::Scenario;
fn main() {
    let sc = Scenario::builtin_default();
    let k = sc.kinematics(); let r = sc.region();
    let pred = mobipulator::control::predict_debug(&k, &r, &sc.path);
    let (mut x, mut s) = (Pose2::new(-0.10795, -0.055, (-5f64).to_radians()), 0.0);
    let pol = ShapePolicy { target: AlphaPolicy::Mid, gain: 300.0, end_margin: 0.0005, end_margin_fraction: 0.2 };
    let mut worst = (1.0, 0.0);
    for i in 0..400 {
        let ro = pred.rollout(x, s, 1.0, &pol, 0.5, 0.05);
        if ro.min_clearance < worst.0 { worst = (ro.min_clearance, s); }
        if i % 20 == 0 { println!("s={s:.3} x={:.4} y={:.4} th={:.1} clr={:?}", x.x, x.y, x.theta.to_degrees(), r.clearances(&x).map(|c| (c*1e4).round()/1e4)); }
        x = ro.end_shape; s = ro.end_s;
    }
    println!("worst {worst:?}");
}

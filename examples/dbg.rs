use mobipulator::control::{ShapePolicy, AlphaPolicy};
use mobipulator::model::Pose2;
use mobipulator::scenario::Scenario;
fn main() {
    let sc = Scenario::builtin_default();
    let k = sc.kinematics(); let r = sc.region();
    let pred = mobipulator::control::predict_debug(&k, &r, &sc.path);
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    for target in [AlphaPolicy::Mid, AlphaPolicy::Max, AlphaPolicy::Min] {
    let (mut x, mut s) = (Pose2::new(args[0], args[1], args[2].to_radians()), args[3]);
    let pol = ShapePolicy { target, gain: 300.0, end_margin: 0.0005, end_margin_fraction: 0.2 };
    println!("{target:?}");
    for i in 0..(args[4] as usize) {
        let seg = r.segment(&x);
        println!("{i} s={s:.4} x={:.4} y={:.4} th={:.1} {:?} clr={:?}", x.x, x.y, x.theta.to_degrees(), seg.map(|g| ((g.length()*1e4).round()/1e4, g.bound_at_max.wheel, g.bound_at_min.wheel, g.switch_kind())), r.clearances(&x).map(|c| (c*1e4).round()/1e4));
        let ro = pred.rollout(x, s, 1.0, &pol, 1.0, 0.05);
        x = ro.end_shape; s = ro.end_s;
        if !ro.stayed_in_h { println!("left H"); break; }
    }
    }
}

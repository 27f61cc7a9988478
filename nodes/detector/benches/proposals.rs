//! Object proposals on a 640x480 sim frame (clutter.yaml, 7 objects): `cargo bench -p detector`.
//! Prints one table row per configuration (times in ms over repeated runs).

use std::time::Instant;

use affgrasp_core::rgbd_crop::{crop_rgbd, CropParams};
use detector::proposals::{propose, ProposalParams, RansacParams, SupportPlane};

fn stats(mut t: Vec<f64>) -> (f64, f64, f64, f64) {
    t.sort_by(f64::total_cmp);
    let mean = t.iter().sum::<f64>() / t.len() as f64;
    (mean, t[t.len() / 2], t[0], t[t.len() - 1])
}

fn time(n: usize, mut f: impl FnMut()) -> Vec<f64> {
    f(); // warm-up
    (0..n)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect()
}

fn main() {
    let fx = affgrasp_fixtures::Fixture::load("clutter");
    let robot = fx.robot_mask();
    let known = ProposalParams::default();
    let fit = ProposalParams {
        plane: SupportPlane::Fit(RansacParams::default()),
        ..Default::default()
    };
    let n = 50;
    println!(
        "machine: {} logical CPUs; frame 640x480 (clutter.yaml)",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(0)
    );
    println!(
        "{:<34} {:>5} {:>9} {:>9} {:>9} {:>9}",
        "case", "runs", "mean ms", "p50 ms", "min ms", "max ms"
    );
    let row = |name: &str, t: Vec<f64>| {
        let (mean, p50, min, max) = stats(t);
        println!("{name:<34} {n:>5} {mean:>9.2} {p50:>9.2} {min:>9.2} {max:>9.2}");
    };
    row(
        "proposals, known table plane",
        time(n, || {
            let p = propose(
                &fx.depth,
                &fx.camera,
                &fx.camera_in_base,
                Some(&robot),
                &known,
            )
            .unwrap();
            assert_eq!(p.len(), 7);
        }),
    );
    row(
        "proposals, RANSAC plane",
        time(n, || {
            let p = propose(
                &fx.depth,
                &fx.camera,
                &fx.camera_in_base,
                Some(&robot),
                &fit,
            )
            .unwrap();
            assert_eq!(p.len(), 7);
        }),
    );
    let props = propose(
        &fx.depth,
        &fx.camera,
        &fx.camera_in_base,
        Some(&robot),
        &known,
    )
    .unwrap();
    row(
        "7 RGB-D crops to 224x224",
        time(n, || {
            for p in &props {
                let c = crop_rgbd(
                    &fx.rgb,
                    Some(&fx.depth),
                    640,
                    480,
                    p.bbox,
                    &CropParams::default(),
                )
                .unwrap();
                assert_eq!(c.rgb.len(), 224 * 224 * 3);
            }
        }),
    );
}

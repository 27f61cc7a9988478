//! Planning time among the scene, on sim-rendered depth frames of the clutter scenes
//! (tests/data/frames): `cargo bench -p primitive_executor --bench planning`.
//!
//! Per scene: the time to build the collision model from the frame, then joint moves from the
//! sim's home to seeded random pre-grasp poses over the table (tcp 12 cm up, pointing down, any
//! yaw), planned blind (table and cell only) and among the scene, side by side. A table row per
//! case: how many moves went straight, over the scene, or were refused, and the planning time
//! p50 / p99 / max in ms, with the ratio of the p50s.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::fixture::{depth_view, Fixture, SIM_HOME};
use common::{planner, top_grasp};
use primitive_executor::scene::{build, view_points, TABLE_TOLERANCE};
use primitive_executor::stages::{Planner, Step};
use primitive_executor::status::Stage;
use primitive_executor::trajectory::{check, joint_move};
use rand::{Rng, SeedableRng};

const MOVES: usize = 60;

struct Row {
    straight: usize,
    over: usize,
    refused: usize,
    ms: Vec<f64>,
}

fn plan_all(p: &Planner, goals: &[nalgebra::Isometry3<f64>]) -> Row {
    let mut row = Row {
        straight: 0,
        over: 0,
        refused: 0,
        ms: Vec::new(),
    };
    for g in goals {
        let t = Instant::now();
        let planned = p.joint_to(Stage::MoveToPreGrasp, &SIM_HOME, g);
        row.ms.push(t.elapsed().as_secs_f64() * 1e3);
        match planned {
            Ok((Step::Move { trajectory, .. }, q1)) => {
                let straight = joint_move(&SIM_HOME, &q1, &p.limits, p.config.sample_period_s);
                if trajectory == straight
                    && check(&straight, &SIM_HOME, &p.ik.chain, &p.limits).is_ok()
                {
                    row.straight += 1;
                } else {
                    row.over += 1;
                }
            }
            _ => row.refused += 1,
        }
    }
    row.ms.sort_by(f64::total_cmp);
    row
}

fn pct(v: &[f64], q: f64) -> f64 {
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    println!(
        "machine: {} logical CPUs; {MOVES} joint moves per case from the sim's home",
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(0)
    );
    println!(
        "{:<34} {:>8} {:>5} {:>8} {:>7} {:>8} {:>8} {:>8} {:>9}",
        "case", "straight", "over", "refused", "cells", "p50 ms", "p99 ms", "max ms", "p50 ratio"
    );
    let blind = planner();
    let mut rng = rand::rngs::StdRng::seed_from_u64(16);
    let goals: Vec<_> = (0..MOVES)
        .map(|_| {
            top_grasp(
                rng.random_range(0.30..0.60),
                rng.random_range(-0.25..0.25),
                0.12,
                rng.random_range(-3.1..3.1),
            )
        })
        .collect();
    let base = plan_all(&blind, &goals);
    let p50_blind = pct(&base.ms, 0.5);
    let print = |name: &str, r: &Row, cells: usize| {
        println!(
            "{name:<34} {:>8} {:>5} {:>8} {cells:>7} {:>8.2} {:>8.2} {:>8.2} {:>9.2}",
            r.straight,
            r.over,
            r.refused,
            pct(&r.ms, 0.5),
            pct(&r.ms, 0.99),
            r.ms[r.ms.len() - 1],
            pct(&r.ms, 0.5) / p50_blind
        );
    };
    print("blind (table and cell only)", &base, 0);
    for name in ["knife_cake_clutter", "knife_cake_tall"] {
        let fx = Fixture::load(name);
        let knife = fx.object_box("knife_1");
        let mut build_ms: Vec<f64> = (0..10)
            .map(|_| {
                let t = Instant::now();
                let points = view_points(&blind, &depth_view(&fx), TABLE_TOLERANCE).unwrap();
                let s = build(&blind, &points, &SIM_HOME, &[knife]).unwrap();
                std::hint::black_box(s);
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        build_ms.sort_by(f64::total_cmp);
        let points = view_points(&blind, &depth_view(&fx), TABLE_TOLERANCE).unwrap();
        let scene = build(&blind, &points, &SIM_HOME, &[knife]).unwrap();
        let cells = scene.map.occupied();
        println!(
            "{name}: collision model built in {:.1} ms (p50 of 10)",
            pct(&build_ms, 0.5)
        );
        let seeing = blind.among(Some(scene));
        print(
            &format!("{name}, among the scene"),
            &plan_all(&seeing, &goals),
            cells,
        );
    }
}

//! The paper's evaluation scenes: two cluttered scenes with three
//! placements each, and their trials.

use super::layout::{assemble, standing, support};
use super::trial::{Trial, run_trial};
use super::{CATALOGUE, CLUTTER_COLOURS, PRESET, SUMMARY, catalogue_epc};
use crate::scene::{Fixture, ObjectRole, ObjectShape, Scenario, SceneObject};

/// Scenes of the paper's evaluation.
pub const PAPER_SCENES: usize = 2;
/// Placements per scene.
pub const PAPER_PLACEMENTS: usize = 3;

/// A tagged catalogue object standing on `f` at `local`.
pub(super) fn tagged(index: usize, f: &Fixture, local: [f64; 2], yaw_rad: f64) -> SceneObject {
    let t = &CATALOGUE[index];
    standing(
        t.name.into(),
        t.shape,
        f,
        local,
        yaw_rad,
        t.colour,
        ObjectRole::Tagged,
        Some(catalogue_epc(index)),
    )
}

pub(super) fn cyl(radius_m: f64, height_m: f64) -> ObjectShape {
    ObjectShape::Cylinder { radius_m, height_m }
}

pub(super) fn cub(x: f64, y: f64, z: f64) -> ObjectShape {
    ObjectShape::Box { size: [x, y, z] }
}

/// An untagged object of a fixed scene: name, shape, support index, place
/// on its top (its own x, y from its centre), yaw, colour, role.
pub(super) type Untagged = (
    &'static str,
    ObjectShape,
    usize,
    [f64; 2],
    f64,
    [u8; 3],
    ObjectRole,
);

/// A fixed scene of the paper's evaluation.
pub(super) struct Layout {
    fixtures: Vec<Fixture>,
    /// The three placement locations: support index and place on its top.
    locations: [(usize, [f64; 2]); 3],
    untagged: Vec<Untagged>,
}

/// The colour of clutter named `name`.
pub(super) fn clutter_colour(name: &str) -> [u8; 3] {
    CLUTTER_COLOURS
        .iter()
        .find(|c| c.0 == name)
        .map_or([128, 128, 128], |c| c.1)
}

/// Scene 1: a kitchen table 1.75 m ahead; locations left, centre, right.
#[rustfmt::skip]
pub(super) fn kitchen_table() -> Layout {
    let (d, c, col) = (ObjectRole::Distractor, ObjectRole::Clutter, clutter_colour);
    Layout {
        fixtures: vec![support("table-1", "table", [1.75, 0.0], [0.8, 1.8, 0.74], 0.0)],
        locations: [(0, [-0.15, 0.55]), (0, [0.05, 0.0]), (0, [-0.1, -0.55])],
        untagged: vec![
            ("red-can", cyl(0.033, 0.12), 0, [0.2, 0.72], 0.0, [186, 30, 42], d),
            ("blue-cup", cyl(0.04, 0.09), 0, [0.22, -0.72], 0.0, [40, 82, 172], d),
            ("orange-box", cub(0.08, 0.12, 0.05), 0, [0.28, -0.2], 0.4, [236, 118, 36], d),
            ("white-mug", cyl(0.04, 0.1), 0, [0.25, 0.32], 0.0, col("white"), c),
            ("green-box", cub(0.1, 0.16, 0.06), 0, [0.22, 0.12], 0.3, col("dark-green"), c),
            ("grey-box", cub(0.2, 0.12, 0.1), 0, [0.28, -0.5], -0.2, col("grey"), c),
            ("black-case", cub(0.12, 0.2, 0.05), 0, [-0.25, 0.2], 0.1, col("black"), c),
            ("beige-jar", cyl(0.05, 0.15), 0, [-0.2, -0.3], 0.0, col("beige"), c),
        ],
    }
}

/// Scene 2: a desk ahead-left and a cabinet ahead-right; locations on the
/// desk's left and right, and on the cabinet beside an orange box.
#[rustfmt::skip]
pub(super) fn desk_and_cabinet() -> Layout {
    let (d, c, col) = (ObjectRole::Distractor, ObjectRole::Clutter, clutter_colour);
    Layout {
        fixtures: vec![
            support("desk-1", "desk", [1.5, 0.42], [0.7, 1.2, 0.72], 0.17),
            support("cabinet-1", "cabinet", [2.2, -0.65], [0.5, 0.9, 1.0], -0.17),
        ],
        locations: [(0, [-0.1, 0.25]), (0, [0.0, -0.3]), (1, [0.0, -0.18])],
        untagged: vec![
            ("orange-box", cub(0.07, 0.07, 0.12), 1, [0.02, 0.1], 0.3, [236, 122, 34], d),
            ("red-box", cub(0.12, 0.08, 0.05), 0, [0.2, 0.0], 0.2, [200, 40, 46], d),
            ("blue-folder", cub(0.22, 0.03, 0.28), 0, [0.25, -0.45], 0.0, [30, 70, 160], d),
            ("white-bottle", cyl(0.04, 0.25), 0, [0.2, 0.45], 0.0, col("white"), c),
            ("black-box", cub(0.2, 0.15, 0.08), 0, [0.22, -0.15], 0.1, col("black"), c),
            ("cyan-mug", cyl(0.04, 0.1), 1, [0.12, -0.36], 0.0, col("cyan"), c),
            ("beige-box", cub(0.12, 0.1, 0.07), 0, [-0.2, -0.05], 0.0, col("beige"), c),
            ("navy-can", cyl(0.035, 0.13), 1, [0.15, 0.32], 0.0, col("navy"), c),
        ],
    }
}

/// The paper's scene `scene` (0 or 1) with placement `placement` (0..3):
/// 0 is a kitchen table 1.75 m ahead with locations left, centre and
/// right; 1 is a desk ahead-left and a cabinet ahead-right, locations on
/// the desk's left and right and on the cabinet (upper right, beside an
/// orange distractor: the paper's one failure). `None` outside the range.
pub fn paper_scenario(scene: usize, placement: usize) -> Option<Scenario> {
    if scene >= PAPER_SCENES || placement >= PAPER_PLACEMENTS {
        return None;
    }
    let layout = if scene == 0 {
        kitchen_table()
    } else {
        desk_and_cabinet()
    };
    let fixtures = layout.fixtures;
    let locations = layout.locations;
    let mut objects: Vec<SceneObject> = layout
        .untagged
        .iter()
        .map(|&(name, shape, f, local, yaw, colour, role)| {
            standing(
                name.into(),
                shape,
                &fixtures[f],
                local,
                yaw,
                colour,
                role,
                None,
            )
        })
        .collect();
    let mut tagged_objects: Vec<SceneObject> = (0..3)
        .map(|k| {
            let (f, local) = locations[(k + placement) % 3];
            tagged(k, &fixtures[f], local, 0.0)
        })
        .collect();
    tagged_objects.append(&mut objects);
    let name = format!("paper-scene-{}-placement-{}", scene + 1, placement + 1);
    let description = format!(
        "{SUMMARY} The paper's scene {} with placement {} (of {PAPER_SCENES} x {PAPER_PLACEMENTS}).",
        scene + 1,
        placement + 1
    );
    Some(assemble(
        &name,
        &description,
        fixtures,
        tagged_objects,
        &mut |_| (0.0, 0.0, 0.0),
    ))
}

/// The preset `pan-tilt-scene`: the paper's scene 1, placement 1.
pub fn preset_scenario() -> Scenario {
    let mut sc = paper_scenario(0, 0).expect("scene 0, placement 0 exists");
    sc.name = PRESET.into();
    sc.description = SUMMARY.into();
    sc
}

/// The seed of the paper trial `(scene, placement)`.
pub fn paper_seed(scene: usize, placement: usize) -> u64 {
    1 + (PAPER_PLACEMENTS * scene + placement) as u64
}

/// The paper's evaluation: 2 scenes x 3 placements, 6 scans with 3 tagged
/// objects each, 18 object trials; deterministic (seed
/// [`paper_seed`]).
pub fn paper_trials() -> Vec<Trial> {
    let mut out = Vec::with_capacity(PAPER_SCENES * PAPER_PLACEMENTS);
    for scene in 0..PAPER_SCENES {
        for placement in 0..PAPER_PLACEMENTS {
            let sc = paper_scenario(scene, placement).expect("in range");
            out.push(
                run_trial(sc, paper_seed(scene, placement))
                    .expect("the paper scenes are valid scenarios"),
            );
        }
    }
    out
}

//! Foxglove's well-known schemas, as typed messages: `foxglove.Time`,
//! `foxglove.FrameTransform` (`/tf`) and `foxglove.SceneUpdate`
//! (`/scene`: the robot's body, the sound ray, obstacle points, the map).
//!
//! Purpose: these are the larger messages of a recording (a map update
//! holds up to 1024 cubes), so they are serialized straight from structs,
//! with no `serde_json::Value` tree built per message.
//!
//! Invariants: every struct declares its fields in alphabetical order, the
//! order in which a `Value` map writes its keys, so the bytes are those of
//! the `json!` form that earlier recordings hold (unit-tested here, and
//! `simulate --record` files are byte-identical). Empty lists Foxglove
//! requires (`deletions`, `spheres`, …) are written as `[]`.

use crate::clock::Time;
use serde::Serialize;

/// `foxglove.Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub(crate) struct Stamp {
    nsec: u64,
    sec: u64,
}

impl Stamp {
    /// The daemon's clock time `t`.
    pub(crate) fn of(t: Time) -> Stamp {
        let ns = t.as_nanos();
        Stamp {
            nsec: ns % 1_000_000_000,
            sec: ns / 1_000_000_000,
        }
    }
}

/// An always-empty list.
type Empty = [u8; 0];

/// `foxglove.Vector3`, m.
#[derive(Debug, Clone, Copy, Serialize)]
struct Vec3 {
    x: f64,
    y: f64,
    z: f64,
}

/// `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, Serialize)]
struct Quat {
    w: f64,
    x: f64,
    y: f64,
    z: f64,
}

impl Quat {
    /// A rotation by `yaw` (rad, counter-clockwise) about z.
    fn yaw(yaw: f64) -> Quat {
        Quat {
            w: (yaw / 2.0).cos(),
            x: 0.0,
            y: 0.0,
            z: (yaw / 2.0).sin(),
        }
    }
}

/// `foxglove.Pose`.
#[derive(Debug, Clone, Copy, Serialize)]
struct Pose {
    orientation: Quat,
    position: Vec3,
}

fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    Pose {
        orientation: Quat::yaw(yaw),
        position: Vec3 { x, y, z },
    }
}

/// `foxglove.Color`, each 0–1.
#[derive(Debug, Clone, Copy, Serialize)]
struct Color {
    a: f64,
    b: f64,
    g: f64,
    r: f64,
}

const fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { a, b, g, r }
}

/// `foxglove.CubePrimitive`.
#[derive(Debug, Clone, Copy, Serialize)]
struct Cube {
    color: Color,
    pose: Pose,
    size: Vec3,
}

/// `foxglove.ArrowPrimitive`.
#[derive(Debug, Clone, Copy, Serialize)]
struct Arrow {
    color: Color,
    head_diameter: f64,
    head_length: f64,
    pose: Pose,
    shaft_diameter: f64,
    shaft_length: f64,
}

/// `foxglove.SceneEntity`: cubes and arrows only.
#[derive(Debug, Serialize)]
struct Entity<'a> {
    arrows: &'a [Arrow],
    cubes: &'a [Cube],
    cylinders: Empty,
    frame_id: &'a str,
    frame_locked: bool,
    id: &'a str,
    lifetime: Stamp,
    lines: Empty,
    metadata: Empty,
    models: Empty,
    spheres: Empty,
    texts: Empty,
    timestamp: Stamp,
    triangles: Empty,
}

fn entity<'a>(
    t: Time,
    frame_id: &'a str,
    id: &'a str,
    cubes: &'a [Cube],
    arrows: &'a [Arrow],
) -> Entity<'a> {
    Entity {
        arrows,
        cubes,
        cylinders: [],
        frame_id,
        frame_locked: true,
        id,
        lifetime: Stamp::of(Time::ZERO),
        lines: [],
        metadata: [],
        models: [],
        spheres: [],
        texts: [],
        timestamp: Stamp::of(t),
        triangles: [],
    }
}

/// `foxglove.SceneUpdate`, ready to serialize: it owns its primitives.
#[derive(Debug)]
pub(crate) struct SceneMsg {
    t: Time,
    body: Option<Cube>,
    ray: Option<Arrow>,
    /// The `odom` entity (`map` or `robot_map`) and its cubes, if any.
    cubes: Vec<Cube>,
    cubes_id: &'static str,
}

impl Serialize for SceneMsg {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Update<'a> {
            deletions: Empty,
            entities: &'a [Entity<'a>],
        }
        let body: &[Cube] = self.body.as_slice();
        let ray: &[Arrow] = self.ray.as_slice();
        let both = [
            entity(self.t, "base_link", "robot", body, ray),
            entity(self.t, "odom", self.cubes_id, &self.cubes, &[]),
        ];
        // The robot entity when there is a body; the odom one when it has
        // cubes, or when it is the map update (no body) even if empty.
        let entities = match (self.body.is_some(), self.cubes.is_empty()) {
            (true, true) => &both[..1],
            (true, false) => &both[..],
            (false, _) => &both[1..],
        };
        Update {
            deletions: [],
            entities,
        }
        .serialize(s)
    }
}

/// The `/scene` message: the robot's body and the heard sound ray in
/// `base_link`; `obstacles` (x, y in `odom`, m) as small cubes (entity
/// `map`, present only when there are obstacles).
pub(crate) fn scene(t: Time, bearing_rad: Option<f64>, obstacles: &[(f64, f64)]) -> SceneMsg {
    let body = Cube {
        color: rgba(0.2, 0.4, 0.9, 0.8),
        pose: pose(0.0, 0.0, 0.05, 0.0),
        size: Vec3 {
            x: 0.3,
            y: 0.25,
            z: 0.1,
        },
    };
    let ray = bearing_rad.map(|b| Arrow {
        color: rgba(1.0, 0.6, 0.0, 1.0),
        head_diameter: 0.06,
        head_length: 0.1,
        pose: pose(0.0, 0.0, 0.12, b),
        shaft_diameter: 0.02,
        shaft_length: 1.0,
    });
    let size = Vec3 {
        x: 0.05,
        y: 0.05,
        z: 0.1,
    };
    let cubes = obstacles.iter().map(|&(x, y)| Cube {
        color: rgba(0.9, 0.1, 0.1, 0.7),
        pose: pose(x, y, 0.05, 0.0),
        size,
    });
    SceneMsg {
        t,
        body: Some(body),
        ray,
        cubes: cubes.collect(),
        cubes_id: "map",
    }
}

/// A `/scene` update holding only the robot's map: the occupied cells of
/// its grid (x, y in `odom`, m) as grey cubes of `cell_m`, one entity
/// (`robot_map`) that each update replaces.
pub(crate) fn map_scene(t: Time, cells: &[(f64, f64)], cell_m: f64) -> SceneMsg {
    let size = Vec3 {
        x: cell_m,
        y: cell_m,
        z: 0.04,
    };
    let cubes = cells.iter().map(|&(x, y)| Cube {
        color: rgba(0.35, 0.35, 0.35, 0.8),
        pose: pose(x, y, 0.02, 0.0),
        size,
    });
    SceneMsg {
        t,
        body: None,
        ray: None,
        cubes: cubes.collect(),
        cubes_id: "robot_map",
    }
}

/// `foxglove.FrameTransform`.
#[derive(Debug, Serialize)]
pub(crate) struct FrameTransformMsg {
    child_frame_id: &'static str,
    parent_frame_id: &'static str,
    rotation: Quat,
    timestamp: Stamp,
    translation: Vec3,
}

/// The `/tf` message: odometry pose as `odom` → `base_link`.
pub(crate) fn frame_transform(t: Time, x_m: f64, y_m: f64, yaw_rad: f64) -> FrameTransformMsg {
    FrameTransformMsg {
        child_frame_id: "base_link",
        parent_frame_id: "odom",
        rotation: Quat::yaw(yaw_rad),
        timestamp: Stamp::of(t),
        translation: Vec3 {
            x: x_m,
            y: y_m,
            z: 0.0,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{Value, json};

    fn quat_z(yaw: f64) -> Value {
        json!({"x": 0.0, "y": 0.0, "z": (yaw / 2.0).sin(), "w": (yaw / 2.0).cos()})
    }

    fn pose_v(x: f64, y: f64, z: f64, yaw: f64) -> Value {
        json!({"position": {"x": x, "y": y, "z": z}, "orientation": quat_z(yaw)})
    }

    fn entity_v(t: Time, frame: &str, id: &str, cubes: &[Value], arrows: &[Value]) -> Value {
        json!({
            "timestamp": Stamp::of(t), "frame_id": frame, "id": id,
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": true, "metadata": [],
            "arrows": arrows, "cubes": cubes, "spheres": [], "cylinders": [], "lines": [],
            "triangles": [], "texts": [], "models": [],
        })
    }

    /// The `json!` form the recordings of sessions before s22 were written
    /// in: the typed messages must write exactly its bytes.
    fn scene_v(t: Time, bearing: Option<f64>, obstacles: &[(f64, f64)]) -> Value {
        let body = json!({"pose": pose_v(0.0, 0.0, 0.05, 0.0), "size": {"x": 0.3, "y": 0.25, "z": 0.1},
            "color": {"r": 0.2, "g": 0.4, "b": 0.9, "a": 0.8}});
        let rays: Vec<Value> = bearing
            .map(|b| json!({"pose": pose_v(0.0, 0.0, 0.12, b), "shaft_length": 1.0, "shaft_diameter": 0.02,
                "head_length": 0.1, "head_diameter": 0.06, "color": {"r": 1.0, "g": 0.6, "b": 0.0, "a": 1.0}}))
            .into_iter()
            .collect();
        let cubes: Vec<Value> = obstacles
            .iter()
            .map(|&(x, y)| {
                json!({"pose": pose_v(x, y, 0.05, 0.0), "size": {"x": 0.05, "y": 0.05, "z": 0.1},
                "color": {"r": 0.9, "g": 0.1, "b": 0.1, "a": 0.7}})
            })
            .collect();
        let mut entities = vec![entity_v(t, "base_link", "robot", &[body], &rays)];
        if !obstacles.is_empty() {
            entities.push(entity_v(t, "odom", "map", &cubes, &[]));
        }
        json!({"deletions": [], "entities": entities})
    }

    fn map_v(t: Time, cells: &[(f64, f64)], cell_m: f64) -> Value {
        let cubes: Vec<Value> = cells
            .iter()
            .map(|&(x, y)| {
                json!({"pose": pose_v(x, y, 0.02, 0.0), "size": {"x": cell_m, "y": cell_m, "z": 0.04},
                "color": {"r": 0.35, "g": 0.35, "b": 0.35, "a": 0.8}})
            })
            .collect();
        json!({"deletions": [], "entities": [entity_v(t, "odom", "robot_map", &cubes, &[])]})
    }

    fn text(v: &impl Serialize) -> String {
        serde_json::to_string(v).expect("serializes")
    }

    #[test]
    fn typed_scenes_and_transforms_write_the_json_forms_bytes() {
        let t = Time::from_nanos(12_345_678_901);
        let obstacles = [(1.0, -0.25), (0.1 + 0.2, 3.0e-7)];
        for bearing in [None, Some(0.7), Some(-2.9)] {
            for obs in [&obstacles[..0], &obstacles[..]] {
                assert_eq!(
                    text(&scene(t, bearing, obs)),
                    text(&scene_v(t, bearing, obs))
                );
            }
        }
        for cells in [&obstacles[..0], &obstacles[..]] {
            assert_eq!(
                text(&map_scene(t, cells, 0.05)),
                text(&map_v(t, cells, 0.05))
            );
        }
        let tf = json!({
            "timestamp": Stamp::of(t),
            "parent_frame_id": "odom",
            "child_frame_id": "base_link",
            "translation": {"x": 1.5, "y": -0.2, "z": 0.0},
            "rotation": quat_z(1.1),
        });
        assert_eq!(text(&frame_transform(t, 1.5, -0.2, 1.1)), text(&tf));
        assert_eq!(text(&Stamp::of(t)), r#"{"nsec":345678901,"sec":12}"#);
    }
}

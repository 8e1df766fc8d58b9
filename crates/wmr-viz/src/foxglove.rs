//! A run as an MCAP file for Foxglove (`wmr run --mcap FILE`): JSON-encoded
//! channels on Foxglove's schemas, so its 3D and Plot panels show the run
//! without a converter.
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/robot/pose` | `foxglove.PoseInFrame` | the true pose |
//! | `/robot/estimate` | `foxglove.PoseInFrame` | the filter's pose |
//! | `/reference/pose` | `foxglove.PoseInFrame` | the reference point, facing its direction of travel |
//! | `/obstacles` | `foxglove.SceneUpdate` | each obstacle's avoidance (l) and detection (L) ellipses, once at t = 0, for the whole run |
//! | `/slip` | `wmr.SlipEstimate` | `i_L`, `i_R`, `δ`: estimate, ±3σ bounds and truth |
//!
//! Every pose is in the frame `world` (z = 0). Messages are stamped with
//! the run's time from 0 (`log_time` in nanoseconds).
//!
//! # References
//!
//! - MCAP, <https://mcap.dev/spec>; Foxglove schemas,
//!   <https://docs.foxglove.dev/docs/visualization/message-schemas/introduction>.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::Path;

use serde_json::{Value, json};

use wmr_scenario::output;
use wmr_scenario::{LogRow, ObstacleSpec, RunLog, Scenario};

use crate::error::VizError;

/// The frame every message is in.
pub const FRAME: &str = "world";

/// The topics written, in channel order: `(topic, schema name)`.
pub const TOPICS: [(&str, &str); 5] = [
    ("/robot/pose", "foxglove.PoseInFrame"),
    ("/robot/estimate", "foxglove.PoseInFrame"),
    ("/reference/pose", "foxglove.PoseInFrame"),
    ("/obstacles", "foxglove.SceneUpdate"),
    ("/slip", "wmr.SlipEstimate"),
];

/// Vertices of each drawn ellipse.
const ELLIPSE_VERTICES: usize = 72;

fn time_schema() -> Value {
    json!({
        "type": "object",
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}
        }
    })
}

fn xyz_schema(names: &[&str]) -> Value {
    let props: serde_json::Map<String, Value> = names
        .iter()
        .map(|n| ((*n).to_string(), json!({"type": "number"})))
        .collect();
    json!({"type": "object", "properties": props, "required": names})
}

fn pose_schema() -> Value {
    json!({
        "title": "foxglove.Pose",
        "type": "object",
        "properties": {
            "position": xyz_schema(&["x", "y", "z"]),
            "orientation": xyz_schema(&["x", "y", "z", "w"])
        },
        "required": ["position", "orientation"]
    })
}

/// The JSON Schema of a topic's messages (Foxglove's field layout; only
/// the fields this writer fills are listed for the scene).
fn schema(name: &str) -> Value {
    match name {
        "foxglove.PoseInFrame" => json!({
            "title": "foxglove.PoseInFrame",
            "description": "A timestamped pose in a reference frame",
            "type": "object",
            "properties": {
                "timestamp": time_schema(),
                "frame_id": {"type": "string"},
                "pose": pose_schema()
            },
            "required": ["timestamp", "frame_id", "pose"]
        }),
        "foxglove.SceneUpdate" => {
            let color = xyz_schema(&["r", "g", "b", "a"]);
            let line = json!({
                "title": "foxglove.LinePrimitive",
                "type": "object",
                "properties": {
                    "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
                    "pose": pose_schema(),
                    "thickness": {"type": "number"},
                    "scale_invariant": {"type": "boolean"},
                    "points": {"type": "array", "items": xyz_schema(&["x", "y", "z"])},
                    "color": color,
                    "colors": {"type": "array", "items": xyz_schema(&["r", "g", "b", "a"])},
                    "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}}
                }
            });
            let empty = json!({"type": "array", "items": {"type": "object"}});
            json!({
                "title": "foxglove.SceneUpdate",
                "description": "An update to the entities of a 3D scene",
                "type": "object",
                "properties": {
                    "deletions": empty,
                    "entities": {"type": "array", "items": {
                        "title": "foxglove.SceneEntity",
                        "type": "object",
                        "properties": {
                            "timestamp": time_schema(),
                            "frame_id": {"type": "string"},
                            "id": {"type": "string"},
                            "lifetime": time_schema(),
                            "frame_locked": {"type": "boolean"},
                            "metadata": {"type": "array", "items": xyz_schema(&[])},
                            "arrows": empty, "cubes": empty, "spheres": empty,
                            "cylinders": empty, "lines": {"type": "array", "items": line},
                            "triangles": empty, "texts": empty, "models": empty
                        }
                    }}
                }
            })
        }
        _ => {
            let mut props = serde_json::Map::new();
            props.insert("timestamp".into(), time_schema());
            for p in SLIP {
                for suffix in ["", "_lower", "_upper", "_true"] {
                    props.insert(format!("{p}{suffix}"), json!({"type": "number"}));
                }
            }
            json!({
                "title": "wmr.SlipEstimate",
                "description": "The slip estimates i_L, i_R, delta with their ±3σ bounds and the truth",
                "type": "object",
                "properties": props
            })
        }
    }
}

/// The slip parameters of `/slip`, in field order.
const SLIP: [&str; 3] = ["i_l", "i_r", "delta"];

fn stamp(t: f64) -> (u64, Value) {
    let ns = (t.max(0.0) * 1e9).round() as u64;
    (
        ns,
        json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000}),
    )
}

fn pose_msg(stamp: &Value, x: f64, y: f64, theta: f64) -> Value {
    let (s, c) = (0.5 * theta).sin_cos();
    json!({
        "timestamp": stamp,
        "frame_id": FRAME,
        "pose": {
            "position": {"x": x, "y": y, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": s, "w": c}
        }
    })
}

/// The avoidance and detection ellipses of the obstacles (eq 21: the
/// region `((x − x_o)/α_c)² + ((y − y_o)/β_c)² ≤ ρ²` for ρ = l and L).
fn scene(obstacles: &[ObstacleSpec]) -> Value {
    let zero = json!({"sec": 0, "nsec": 0});
    let identity = json!({
        "position": {"x": 0.0, "y": 0.0, "z": 0.0},
        "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    });
    let entities: Vec<Value> = obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let lines: Vec<Value> = [(o.l, [0.43, 0.0, 0.24]), (o.big_l, [0.9, 0.63, 0.0])]
                .into_iter()
                .map(|(rho, [r, g, b])| {
                    let points: Vec<Value> = (0..ELLIPSE_VERTICES)
                        .map(|k| {
                            let a = k as f64 * std::f64::consts::TAU / ELLIPSE_VERTICES as f64;
                            json!({
                                "x": o.x + rho * o.alpha_c * a.cos(),
                                "y": o.y + rho * o.beta_c * a.sin(),
                                "z": 0.0
                            })
                        })
                        .collect();
                    json!({
                        "type": 1,
                        "pose": identity,
                        "thickness": 0.04,
                        "scale_invariant": false,
                        "points": points,
                        "color": {"r": r, "g": g, "b": b, "a": 1.0},
                        "colors": [],
                        "indices": []
                    })
                })
                .collect();
            json!({
                "timestamp": zero,
                "frame_id": FRAME,
                "id": format!("obstacle-{i}"),
                "lifetime": zero,
                "frame_locked": false,
                "metadata": [
                    {"key": "l", "value": o.l.to_string()},
                    {"key": "L", "value": o.big_l.to_string()}
                ],
                "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
                "lines": lines, "triangles": [], "texts": [], "models": []
            })
        })
        .collect();
    json!({"deletions": [], "entities": entities})
}

fn slip_msg(stamp: &Value, r: &LogRow) -> Value {
    let mut m = serde_json::Map::new();
    m.insert("timestamp".into(), stamp.clone());
    for (name, est, var, truth) in [
        ("i_l", r.est_i_l, r.var_i_l, r.i_l),
        ("i_r", r.est_i_r, r.var_i_r, r.i_r),
        ("delta", r.est_delta, r.var_delta, r.delta),
    ] {
        let s3 = 3.0 * var.max(0.0).sqrt();
        m.insert(name.into(), json!(est));
        m.insert(format!("{name}_lower"), json!(est - s3));
        m.insert(format!("{name}_upper"), json!(est + s3));
        m.insert(format!("{name}_true"), json!(truth));
    }
    Value::Object(m)
}

/// The reference's direction of travel at row `k` (from its neighbours).
fn reference_heading(rows: &[LogRow], k: usize) -> f64 {
    let (a, b) = match (k.checked_sub(1), rows.get(k + 1)) {
        (_, Some(next)) => (&rows[k], next),
        (Some(prev), None) => (&rows[prev], &rows[k]),
        (None, None) => return 0.0,
    };
    (b.ref_y - a.ref_y).atan2(b.ref_x - a.ref_x)
}

fn mcap_err(path: &Path, e: impl std::fmt::Display) -> VizError {
    VizError::Mcap {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Write the run to `w` as MCAP (uncompressed chunks, with the summary and
/// message indexes Foxglove seeks with). `path` names the file in errors.
///
/// # Errors
///
/// [`VizError::Mcap`] from the writer or the encoder.
pub fn write_mcap_to<W: Write + Seek>(
    w: W,
    path: &Path,
    sc: &Scenario,
    log: &RunLog,
) -> Result<(), VizError> {
    let e = |x: mcap::McapError| mcap_err(path, x);
    let mut out = mcap::WriteOptions::new()
        .compression(None)
        .profile("")
        .library(output::GENERATOR)
        .create(w)
        .map_err(e)?;
    let mut ids = [0u16; TOPICS.len()];
    let mut schemas: BTreeMap<&str, u16> = BTreeMap::new();
    for (i, (topic, name)) in TOPICS.iter().enumerate() {
        let sid = match schemas.get(name) {
            Some(&id) => id,
            None => {
                let text = serde_json::to_vec(&schema(name)).map_err(|x| mcap_err(path, x))?;
                let id = out.add_schema(name, "jsonschema", &text).map_err(e)?;
                schemas.insert(name, id);
                id
            }
        };
        ids[i] = out
            .add_channel(sid, topic, "json", &BTreeMap::new())
            .map_err(e)?;
    }
    let mut seq = [0u32; TOPICS.len()];
    let mut put = |out: &mut mcap::Writer<W>, i: usize, t: u64, v: &Value| {
        let data = serde_json::to_vec(v).map_err(|x| mcap_err(path, x))?;
        seq[i] += 1;
        let header = mcap::records::MessageHeader {
            channel_id: ids[i],
            sequence: seq[i],
            log_time: t,
            publish_time: t,
        };
        out.write_to_known_channel(&header, &data).map_err(e)
    };
    put(&mut out, 3, 0, &scene(&sc.obstacles))?;
    for (k, r) in log.rows.iter().enumerate() {
        let (t, st) = stamp(r.t);
        put(&mut out, 0, t, &pose_msg(&st, r.x, r.y, r.theta))?;
        put(
            &mut out,
            1,
            t,
            &pose_msg(&st, r.est_x, r.est_y, r.est_theta),
        )?;
        let heading = reference_heading(&log.rows, k);
        put(&mut out, 2, t, &pose_msg(&st, r.ref_x, r.ref_y, heading))?;
        put(&mut out, 4, t, &slip_msg(&st, r))?;
    }
    out.finish().map_err(e)?;
    Ok(())
}

/// Write the run to `path` as MCAP, atomically (a temporary file, synced,
/// then renamed; `path` is untouched on failure).
///
/// # Errors
///
/// [`VizError::Mcap`], or [`VizError::Scenario`] for the file.
///
/// # Example
///
/// ```
/// use wmr_scenario::{simulate, Estimator, Scenario};
/// let mut sc = Scenario::builtin("paper-line")?;
/// sc.duration = 1.0;
/// let log = simulate(&sc, Estimator::Aukf, 0)?;
/// let path = std::env::temp_dir().join(format!("wmr-doc-{}.mcap", std::process::id()));
/// wmr_viz::foxglove::write_mcap(&path, &sc, &log)?;
/// let bytes = std::fs::read(&path).unwrap();
/// assert!(bytes.starts_with(b"\x89MCAP0\r\n"));
/// # std::fs::remove_file(&path).ok();
/// # Ok::<(), wmr_viz::VizError>(())
/// ```
pub fn write_mcap(path: &Path, sc: &Scenario, log: &RunLog) -> Result<(), VizError> {
    output::stream_file_atomic(path, |w| write_mcap_to(w, path, sc, log))
}

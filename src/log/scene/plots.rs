//! The plotted values: the viewer channels `/STAGE/scene/plots` (the
//! grains with each particle frame), `/STAGE/scene/contacts` (one message
//! per bed contact) and `/mpt/scene/collisions` (one per particle
//! collision), copies of the data channels' values that the layouts plot,
//! rounded and in units whose tick labels are short (heights in mm,
//! velocities in cm/s). Each event has its own topic: a Plot legend shows
//! the value of its topic's last message, which must be of that series.
//!
//! Lichtblick 1.10.8 shows a plotted number in a legend with all its
//! digits (`0.030000000000000002`), and its message paths cannot round or
//! scale one; its y axis is a little narrower than decimal tick labels
//! (`.030` for 0.030). A text value is shown as it is and plotted as the
//! number it reads, so these channels write each value as text, rounded:
//! heights to 0.1 mm, velocities to 0.1 cm/s, streamwise positions to the
//! millimetre (in m). A `foxglove.SceneUpdate` whose entities draw
//! nothing, their values in the metadata.
//!
//! Viewer only: the data channels (`/STAGE/state`, `/STAGE/bed`,
//! `/mpt/collision`) hold every value in full.

use std::io::Write as _;

use super::*;

/// The id of the frame's entity on `/STAGE/scene/plots`.
pub const PLOTS_ENTITY: &str = "grains";
/// The id of a bed contact's entity on `/STAGE/scene/contacts`.
pub const BED_EVENT: &str = "bed";
/// The id of a particle collision's entity on `/mpt/scene/collisions`.
pub const COLLISION_EVENT: &str = "collision";
/// How many grains (by index in the state) the plots follow, at most.
pub const FOLLOWED: usize = 3;

/// `v` to `decimals` decimal places, as text (`-0.0` written `0.0`).
#[derive(Debug, Clone, Copy)]
pub struct Fixed(pub f64, pub usize);

impl std::fmt::Display for Fixed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let Fixed(v, d) = *self;
        let scale = 10f64.powi(d as i32);
        let v = if (v * scale).round() == 0.0 { 0.0 } else { v };
        write!(f, "{v:.d$}")
    }
}

/// A height (m) in mm, to 0.1 mm.
pub fn mm(y: f64) -> Fixed {
    Fixed(y * 1e3, 1)
}

/// A velocity (m/s) in cm/s, to 0.1 cm/s.
pub fn cm_s(u: f64) -> Fixed {
    Fixed(u * 1e2, 1)
}

/// A streamwise position (m) in m, to the millimetre.
pub fn m3(x: f64) -> Fixed {
    Fixed(x, 3)
}

/// The JSON of a `SceneUpdate` of one entity `id` stamped `t` whose
/// metadata `pairs` writes (`(key, value)` pairs: keys and values need no
/// escapes), as `serde_json` writes the scene, appended to `out`.
fn write_entity(
    out: &mut Vec<u8>,
    t: Time,
    id: &str,
    pairs: impl FnOnce(&mut dyn FnMut(std::fmt::Arguments<'_>, std::fmt::Arguments<'_>)),
) {
    let e = entity(t, "\u{1}".into(), Vec::new(), Vec::new(), Vec::new());
    let json = serde_json::to_string(&e).expect("an entity serialises");
    let id_at = json.find("\\u0001").expect("the id's mark");
    let meta_at = json.find("\"metadata\":[]").expect("empty metadata") + "\"metadata\":[".len();
    out.extend_from_slice(b"{\"deletions\":[],\"entities\":[");
    out.extend_from_slice(&json.as_bytes()[..id_at]);
    out.extend_from_slice(id.as_bytes());
    out.extend_from_slice(&json.as_bytes()[id_at + 6..meta_at]);
    let mut first = true;
    pairs(&mut |k, v| {
        if !first {
            out.push(b',');
        }
        first = false;
        let _ = write!(out, "{{\"key\":\"{k}\",\"value\":\"{v}\"}}");
    });
    out.extend_from_slice(&json.as_bytes()[meta_at..]);
    out.extend_from_slice(b"]}");
}

/// One grain of a frame: `x` (m, in the domain), `y` (m), `u` (m/s) and
/// the fluctuations seen `u'`, `v'` (m/s, with turbulence).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotGrain {
    /// Streamwise position in the domain, m.
    pub x: f64,
    /// Height of the centre, m.
    pub y: f64,
    /// Streamwise velocity, m/s.
    pub u: f64,
    /// `u'` and `v'`, m/s (turbulent runs).
    pub fluct: Option<(f64, f64)>,
}

/// The message of `/STAGE/scene/plots` at a particle frame stamped `t`:
/// the entity `grains`, whose metadata gives, for the grains at indices
/// `0 .. min(3, N)` of the state, `y_I` (mm), `u_I` (cm/s) and, with
/// turbulence, `uf_I`, `vf_I` (cm/s); then for every grain in the state's
/// order `x` (m, to the mm) and `y` (mm), which an x–y plot pairs by
/// index.
pub fn write_plots(out: &mut Vec<u8>, t: Time, grains: &[PlotGrain]) {
    write_entity(out, t, PLOTS_ENTITY, |kv| {
        for (i, g) in grains.iter().take(FOLLOWED).enumerate() {
            kv(format_args!("y_{i}"), format_args!("{}", mm(g.y)));
            kv(format_args!("u_{i}"), format_args!("{}", cm_s(g.u)));
            if let Some((uf, vf)) = g.fluct {
                kv(format_args!("uf_{i}"), format_args!("{}", cm_s(uf)));
                kv(format_args!("vf_{i}"), format_args!("{}", cm_s(vf)));
            }
        }
        for g in grains {
            kv(format_args!("x"), format_args!("{}", m3(g.x)));
            kv(format_args!("y"), format_args!("{}", mm(g.y)));
        }
    });
}

/// The message of `/STAGE/scene/contacts` of a bed contact at height `y`
/// (m) with velocities out `u_out`, `v_out` (m/s): the entity `bed`, its
/// metadata `y` (mm), `u_out`, `v_out` (cm/s).
pub fn write_bed_event(out: &mut Vec<u8>, t: Time, y: f64, u_out: f64, v_out: f64) {
    write_entity(out, t, BED_EVENT, |kv| {
        kv(format_args!("y"), format_args!("{}", mm(y)));
        kv(format_args!("u_out"), format_args!("{}", cm_s(u_out)));
        kv(format_args!("v_out"), format_args!("{}", cm_s(v_out)));
    });
}

/// The message of `/mpt/scene/collisions` of a particle collision whose first
/// grain is at height `yi` (m): the entity `collision`, its metadata `yi`
/// (mm).
pub fn write_collision_event(out: &mut Vec<u8>, t: Time, yi: f64) {
    write_entity(out, t, COLLISION_EVENT, |kv| {
        kv(format_args!("yi"), format_args!("{}", mm(yi)));
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta(json: &[u8]) -> (serde_json::Value, Vec<(String, String)>) {
        let v: serde_json::Value = serde_json::from_slice(json).unwrap();
        let kv = v["entities"][0]["metadata"]
            .as_array()
            .unwrap()
            .iter()
            .map(|kv| {
                (
                    kv["key"].as_str().unwrap().to_string(),
                    kv["value"].as_str().unwrap().to_string(),
                )
            })
            .collect();
        (v, kv)
    }

    #[test]
    fn the_plotted_values_are_rounded_in_short_units_and_a_valid_scene() {
        assert_eq!(mm(0.030000000000000002).to_string(), "30.0");
        assert_eq!(mm(0.0123456).to_string(), "12.3");
        assert_eq!(cm_s(1.0395564787376943).to_string(), "104.0");
        assert_eq!(cm_s(-0.0004).to_string(), "0.0");
        assert_eq!(m3(5.1234567).to_string(), "5.123");
        let t = Time { sec: 1, nsec: 5 };
        let g = |x, y, u| PlotGrain {
            x,
            y,
            u,
            fluct: Some((0.012, -0.034)),
        };
        let grains = [
            g(0.1, 0.0123, 0.5),
            g(0.2, 0.0045, 1.25),
            g(0.3, 0.006, -0.1),
            g(0.4, 0.007, 0.2),
        ];
        let mut out = Vec::new();
        write_plots(&mut out, t, &grains);
        let (v, kv) = meta(&out);
        assert_eq!(v["entities"][0]["id"], "grains");
        // what serde writes for the same entity, with its metadata
        let mut e = entity(t, "grains".into(), Vec::new(), Vec::new(), Vec::new());
        e.metadata = kv
            .iter()
            .map(|(k, v)| KeyValue {
                key: Box::leak(k.clone().into_boxed_str()),
                value: v.clone(),
            })
            .collect();
        let want = serde_json::to_vec(&SceneUpdate {
            deletions: [],
            entities: vec![e],
        })
        .unwrap();
        assert!(out == want, "{}", String::from_utf8_lossy(&out));
        let get = |k: &str| -> Vec<&str> {
            kv.iter()
                .filter(|p| p.0 == k)
                .map(|p| p.1.as_str())
                .collect()
        };
        assert_eq!(get("y_0"), ["12.3"]);
        assert_eq!(get("u_1"), ["125.0"]);
        assert_eq!(get("uf_2"), ["1.2"]);
        assert_eq!(get("vf_2"), ["-3.4"]);
        assert!(get("y_3").is_empty(), "three grains followed");
        assert_eq!(get("x"), ["0.100", "0.200", "0.300", "0.400"]);
        assert_eq!(get("y"), ["12.3", "4.5", "6.0", "7.0"]);
        let mut out = Vec::new();
        write_bed_event(&mut out, t, 0.0035770067, 0.1839992, 0.2687582);
        let (v, kv) = meta(&out);
        assert_eq!(v["entities"][0]["id"], "bed");
        let want: Vec<(String, String)> = [("y", "3.6"), ("u_out", "18.4"), ("v_out", "26.9")]
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        assert_eq!(kv, want);
        let mut out = Vec::new();
        write_collision_event(&mut out, t, 0.00523973);
        assert_eq!(meta(&out).1, [("yi".to_string(), "5.2".to_string())]);
    }
}

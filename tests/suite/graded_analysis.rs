//! The analyser per size class (MODEL.md §18d): a short graded log's
//! `classes` table and `graded` summary against the log's states read
//! here directly; a one-class log has neither.

use std::collections::BTreeMap;

use bedload::analysis::graded::{model_w_star, Material};
use bedload::log::metadata::{GrainsRecord, MetaRecord};
use mcap::MessageStream;
use serde_json::Value;
use tempfile::TempDir;

use super::common::{record_ok, repo_file, run_in};
use super::pin::decode_data;

const SKIP: f64 = 2.0;

fn analyse(dir: &std::path::Path, log: &str, out: &str) -> (Value, String) {
    let o = run_in(
        dir,
        &[
            "analyse",
            log,
            "--skip",
            &SKIP.to_string(),
            "--plots",
            "none",
            "-o",
            out,
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(dir.join(out).join("summary.json")).unwrap();
    (
        serde_json::from_str(&text).unwrap(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
    )
}

/// A CSV file as rows of column → text.
fn csv(path: &std::path::Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    lines
        .map(|l| {
            head.iter()
                .cloned()
                .zip(l.split(',').map(str::to_string))
                .collect()
        })
        .collect()
}

fn close(a: f64, b: f64, rel: f64, what: &str) {
    assert!(
        (a - b).abs() <= rel * b.abs().max(1e-300),
        "{what}: {a:e} against {b:e}"
    );
}

#[test]
fn a_graded_log_is_analysed_per_class() {
    let dir = TempDir::new().unwrap();
    record_ok(
        dir.path(),
        &[
            "--preset",
            "graded",
            "--set",
            "spt.duration=2",
            "--set",
            "mpt.duration=6",
            "-o",
            "g.mcap",
        ],
    );
    let (s, stdout) = analyse(dir.path(), "g.mcap", "g.analysis");
    let mpt = &s["logs"][0]["stages"]["mpt"];
    let g = &mpt["graded"];
    assert!(g.is_object(), "no graded object: {mpt}");
    assert!(s["logs"][0]["stages"]["spt"].get("graded").is_none());

    // the log read here: the grains record and every analysed state
    let bytes = std::fs::read(dir.path().join("g.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let grains = summary
        .metadata_indexes
        .iter()
        .map(|i| mcap::read::metadata(&bytes, i).unwrap())
        .find(|m| m.name == "bedload.grains")
        .map(|m| GrainsRecord::from_map(&m.metadata).unwrap())
        .expect("bedload.grains");
    let d = grains.diameters();
    let length = grains.sizes.length.unwrap();
    let config = &s["logs"][0]["config"];
    let dt = config["time"]["dt"].as_f64().unwrap();
    let k0 = (SKIP / dt + 1e-9).floor() as u64 + 1;
    let (mut steps, mut count, mut sum_d2u) = (0u64, vec![0u64; d.len()], vec![0.0; d.len()]);
    // the candidates by class, and the entrainments and stops by class
    let (mut made, mut blocked, mut capped) = (
        vec![0u64; d.len()],
        vec![0u64; d.len()],
        vec![0u64; d.len()],
    );
    let mut stops = vec![0u64; d.len()];
    let mut impacts = vec![0u64; d.len()];
    let mut pairs: BTreeMap<(usize, usize), u64> = BTreeMap::new();
    for m in MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.as_str();
        if !["/mpt/state", "/mpt/pickup", "/mpt/bed", "/mpt/collision"].contains(&topic) {
            continue;
        }
        let v = decode_data(&m.channel.message_encoding, &m.data);
        if v["step"].as_u64().unwrap() < k0 {
            continue;
        }
        let class = |v: &Value| v["class"].as_u64().unwrap() as usize;
        if topic == "/mpt/pickup" {
            if v["cause"] == "entrainment" {
                made[class(&v)] += 1;
            }
            continue;
        }
        if topic == "/mpt/bed" {
            stops[class(&v)] += u64::from(v["stopped"].as_bool().unwrap());
            impacts[class(&v)] += 1;
            continue;
        }
        if topic == "/mpt/collision" {
            let (a, b) = (
                v["class_i"].as_u64().unwrap() as usize,
                v["class_j"].as_u64().unwrap() as usize,
            );
            *pairs.entry((a.min(b), a.max(b))).or_default() += 1;
            continue;
        }
        for (key, into) in [
            ("blocked_class", &mut blocked),
            ("capped_class", &mut capped),
        ] {
            for (a, b) in into.iter_mut().zip(v[key].as_array().unwrap()) {
                *a += b.as_u64().unwrap();
            }
        }
        steps += 1;
        let u = v["u"].as_array().unwrap();
        for (c, u) in v["class"].as_array().unwrap().iter().zip(u) {
            let c = c.as_u64().unwrap() as usize;
            count[c] += 1;
            sum_d2u[c] += d[c] * d[c] * u.as_f64().unwrap();
        }
    }
    assert_eq!(mpt["steps"].as_u64().unwrap(), steps);
    let a3 = std::f64::consts::PI / 6.0;

    let classes = g["classes"].as_array().unwrap();
    assert_eq!(classes.len(), d.len());
    let num = |v: &Value, k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"));
    let material = Material::new(
        config["fluid"]["density"].as_f64().unwrap(),
        config["particle"]["density_ratio"].as_f64().unwrap(),
        config["fluid"]["gravity"].as_f64().unwrap(),
    )
    .unwrap();
    let u_star = config["flow"]["shear_velocity"].as_f64().unwrap();
    let (mut sum_p, mut sum_n, mut sum_q) = (0.0, 0.0, 0.0);
    for (i, c) in classes.iter().enumerate() {
        close(num(c, "diameter_m"), d[i], 0.0, "d_i");
        close(
            num(c, "n_mean"),
            count[i] as f64 / steps as f64,
            1e-12,
            "⟨N_i⟩",
        );
        let q = a3 * sum_d2u[i] / (length * steps as f64);
        close(num(c, "q"), q, 1e-9, "q_i");
        close(
            num(c, "w_star"),
            model_w_star(num(c, "q"), num(c, "fraction"), u_star, &material),
            1e-12,
            "W_i*",
        );
        close(
            num(c, "w_star_over_wc"),
            num(c, "w_star") / num(c, "wc_w_star"),
            1e-12,
            "W_i*/W&C",
        );
        // MODEL.md §16 per class, against the log's events and counts
        let span = steps as f64 * dt;
        close(
            num(c, "entrained_per_s"),
            made[i] as f64 / span,
            1e-12,
            "entrained/s",
        );
        let candidates = (made[i] + blocked[i] + capped[i]) as f64;
        assert!(candidates > 0.0, "class {i} had candidates");
        close(
            num(c, "blocked_fraction"),
            blocked[i] as f64 / candidates,
            1e-12,
            "blocked fraction",
        );
        // every stop of an exchange log is a deposition (no rebound pick-up)
        close(
            num(c, "deposited_per_s"),
            stops[i] as f64 / span,
            1e-12,
            "deposited/s",
        );
        let lives = c["lives"].as_u64().expect("lives");
        assert!(lives > 0 && lives <= made[i].min(stops[i]), "lives {lives}");
        for k in ["residence", "step_length"] {
            let unit = if k == "residence" { "s" } else { "d" };
            let (mean, median) = (
                num(c, &format!("{k}_mean_{unit}")),
                num(c, &format!("{k}_median_{unit}")),
            );
            assert!(mean > 0.0 && median > 0.0, "{k} of class {i}: {c}");
        }
        // a life lasts at least a step
        assert!(num(c, "residence_mean_s") >= dt, "{c}");
        // hops (MODEL.md §18d's datum), impacts and stops of the class
        assert_eq!(c["impacts"].as_u64().unwrap(), impacts[i], "impacts {i}");
        assert_eq!(c["stops"].as_u64().unwrap(), stops[i], "stops {i}");
        let hops = c["hop_count"].as_u64().unwrap();
        assert!(
            hops > 0 && hops <= impacts[i],
            "hops {hops} of {}",
            impacts[i]
        );
        assert!(c["hop_height_negative"].as_u64().unwrap() <= hops);
        assert!(num(c, "hop_length_mean_d") > 0.0 && num(c, "hop_duration_mean_s") > 0.0);
        assert!(num(c, "hop_height_mean_d").abs() < 50.0, "{c}");
        sum_p += num(c, "share");
        sum_n += num(c, "n_mean");
        sum_q += num(c, "q");
    }
    close(sum_p, 1.0, 1e-12, "Σ p_i");
    // the fine grains are blocked less than the coarse (MODEL.md §18d)
    assert!(
        num(&classes[0], "blocked_fraction") < num(&classes[1], "blocked_fraction"),
        "{g}"
    );
    // the per-class counts add up to the stage's
    let ex = &mpt["exchange"];
    let total = |k: &str| ex[k].as_u64().unwrap();
    assert_eq!(made.iter().sum::<u64>(), total("entrainments"));
    assert_eq!(blocked.iter().sum::<u64>(), total("blocked"));
    assert_eq!(
        classes
            .iter()
            .map(|c| c["lives"].as_u64().unwrap())
            .sum::<u64>(),
        ex["lives_complete"].as_u64().unwrap()
    );
    // collisions per pair of classes, every pair i ≤ j once
    let by_pair = g["collisions_by_pair"].as_array().unwrap();
    assert_eq!(by_pair.len(), d.len() * (d.len() + 1) / 2);
    for p in by_pair {
        let key = (
            p["i"].as_u64().unwrap() as usize,
            p["j"].as_u64().unwrap() as usize,
        );
        assert!(key.0 <= key.1);
        let n = pairs.get(&key).copied().unwrap_or(0);
        assert_eq!(p["count"].as_u64().unwrap(), n, "{p}");
        close(
            num(p, "per_s"),
            n as f64 / (steps as f64 * dt),
            1e-12,
            "per_s",
        );
    }
    assert_eq!(
        pairs.values().sum::<u64>(),
        mpt["collisions"].as_u64().unwrap()
    );
    let pair_rows = csv(&dir.path().join("g.analysis/class_pairs.csv"));
    assert_eq!(pair_rows.len(), by_pair.len());
    // p(y) per class: each class's own samples, Σ p·Δ = 1 − outside
    let prof = csv(&dir.path().join("g.analysis/class_profile.csv"));
    for (i, &samples) in count.iter().enumerate() {
        let rows: Vec<_> = prof
            .iter()
            .filter(|r| r["class"] == i.to_string())
            .collect();
        let n: u64 = rows
            .iter()
            .map(|r| r["count"].parse::<u64>().unwrap())
            .sum();
        assert!(n <= samples && n > 0, "class {i}: {n} of {samples}");
        let area: f64 = rows
            .iter()
            .map(|r| {
                let w: f64 = r["bin_hi_d_m"].parse::<f64>().unwrap()
                    - r["bin_lo_d_m"].parse::<f64>().unwrap();
                r["p_per_d_m"].parse::<f64>().unwrap() * w
            })
            .sum();
        close(area, n as f64 / samples as f64, 1e-9, "Σ p·Δ of a class");
    }
    // the saltations and lives tables name each row's class
    for (table, key) in [("saltations", "hop_count"), ("lives", "lives")] {
        let rows = csv(&dir.path().join(format!("g.analysis/{table}.csv")));
        for (i, c) in classes.iter().enumerate() {
            let n = rows.iter().filter(|r| r["class"] == i.to_string()).count();
            assert_eq!(n as u64, c[key].as_u64().unwrap(), "{table} of class {i}");
        }
    }
    let doc = std::fs::read_to_string(repo_file("docs/analysing.md")).unwrap();
    for col in pair_rows[0].keys().chain(prof[0].keys()) {
        assert!(
            doc.contains(&format!("`{col}`")),
            "column {col} not in docs/analysing.md"
        );
    }
    // bedload.end's counters
    let end = summary
        .metadata_indexes
        .iter()
        .map(|i| mcap::read::metadata(&bytes, i).unwrap())
        .find(|m| m.name == "bedload.end")
        .expect("bedload.end")
        .metadata;
    let k = &g["counters"];
    for key in ["rebound_hidden_arc", "overlap_pairs"] {
        assert_eq!(k[key].as_u64().unwrap().to_string(), end[key], "{key}");
    }
    let inside: Vec<u64> = serde_json::from_str(&end["contacts_inside_envelope"]).unwrap();
    assert_eq!(
        k["contacts_inside_envelope"].as_u64().unwrap(),
        inside.iter().sum::<u64>()
    );
    assert_eq!(
        k["contacts_inside_envelope_by_class"],
        serde_json::json!(inside)
    );
    close(sum_n, num(mpt, "n_particles"), 1e-12, "Σ ⟨N_i⟩ = N");
    close(sum_q, num(mpt, "q"), 1e-12, "Σ q_i = q");
    close(num(g, "total_q"), num(mpt, "q"), 1e-12, "total q");
    // the exchange statistics' transport weights each grain by its own d_i²
    close(
        num(&mpt["exchange"], "q_mean"),
        sum_q,
        1e-9,
        "exchange ⟨q⟩ = Σ q_i",
    );
    let emr: f64 = classes
        .iter()
        .map(|c| num(c, "share") * num(c, "diameter_m"))
        .sum::<f64>()
        / num(g, "d_m_realised");
    close(
        num(g, "equal_mobility_ratio"),
        emr,
        1e-12,
        "equal-mobility ratio",
    );

    // the table: the same values, one row per class, every column documented
    let rows = csv(&dir.path().join("g.analysis/classes.csv"));
    assert_eq!(rows.len(), d.len());
    for (r, c) in rows.iter().zip(classes) {
        assert_eq!(r["stage"], "mpt");
        close(
            r["q_m2_s"].parse().unwrap(),
            num(c, "q"),
            1e-12,
            "table q_i",
        );
        close(
            r["w_star"].parse().unwrap(),
            num(c, "w_star"),
            1e-12,
            "table W*",
        );
        for col in [
            "entrained_per_s",
            "blocked_fraction",
            "deposited_per_s",
            "residence_mean_s",
            "residence_median_s",
            "step_length_mean_d",
            "step_length_median_d",
        ] {
            close(r[col].parse().unwrap(), num(c, col), 1e-12, col);
        }
        assert_eq!(r["lives"], c["lives"].to_string());
    }
    let doc = std::fs::read_to_string(repo_file("docs/analysing.md")).unwrap();
    for col in rows[0].keys() {
        assert!(
            doc.contains(&format!("`{col}`")),
            "classes column {col} not in docs/analysing.md"
        );
    }
    assert!(dir.path().join("g.analysis/classes.parquet").exists());
    // one printed line per class, and the mixture's
    for i in 0..d.len() {
        assert!(stdout.contains(&format!("mpt: class {i} d ")), "{stdout}");
    }
    assert!(stdout.contains("equal-mobility ratio"), "{stdout}");
    assert!(s["definitions"]["graded"].is_string());
    // clear water: nothing coupled
    assert!(g["u_star_coupled"].is_null() && classes[0]["w_star_coupled"].is_null());
    eprintln!("{}", serde_json::to_string_pretty(g).unwrap());
    eprintln!("{stdout}");
}

#[test]
fn a_one_class_log_has_no_classes() {
    let dir = TempDir::new().unwrap();
    record_ok(
        dir.path(),
        &[
            "--preset",
            "paper",
            "--set",
            "spt.duration=2",
            "--set",
            "mpt.duration=3",
            "-o",
            "p.mcap",
        ],
    );
    let (s, stdout) = analyse(dir.path(), "p.mcap", "p.analysis");
    assert!(!dir.path().join("p.analysis/classes.csv").exists());
    for st in s["logs"][0]["stages"].as_object().unwrap().values() {
        assert!(st.get("graded").is_none());
    }
    assert!(!stdout.contains(": class "), "{stdout}");
    assert!(s["definitions"].get("graded").is_none());
}

/// Every key of a JSON value, at any depth.
fn keys(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                out.push(k.clone());
                keys(x, out);
            }
        }
        Value::Array(a) => a.iter().for_each(|x| keys(x, out)),
        _ => {}
    }
}

#[test]
fn a_one_class_exchange_log_gives_the_one_class_outputs_only() {
    // an exchange log of one class: every per-class output of a graded log
    // absent, the tables' columns and the files those of a one-class log
    let dir = TempDir::new().unwrap();
    record_ok(
        dir.path(),
        &[
            "--preset",
            "exchange",
            "--set",
            "spt.duration=2",
            "--set",
            "mpt.duration=4",
            "-o",
            "x.mcap",
        ],
    );
    let o = run_in(
        dir.path(),
        &["analyse", "x.mcap", "--skip", "1", "-o", "x.analysis"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.path().join("x.analysis");
    let mut files: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut want: Vec<String> = [
        "bed_impacts",
        "collisions",
        "exchange_n",
        "exchange_windows",
        "lives",
        "profile",
        "saltations",
        "window_profiles",
        "windows",
    ]
    .iter()
    .flat_map(|t| [format!("{t}.csv"), format!("{t}.parquet")])
    .chain(
        [
            "contact_heights",
            "exchange_series",
            "fig08_snapshots",
            "fig09_trajectories",
            "fig10_existence_probability",
            "fig11_velocity_profile",
            "fig12_normalised_profile",
            "lives_residence_times",
            "lives_step_lengths",
            "q_star_formulas",
            "saltation_heights",
            "saltation_lengths",
            "window_convergence",
        ]
        .iter()
        .map(|f| format!("{f}.png")),
    )
    .chain(["summary.json".to_string()])
    .collect();
    want.sort();
    assert_eq!(files, want);
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let mut all = Vec::new();
    keys(&s["logs"][0]["stages"], &mut all);
    keys(&s["options"], &mut all);
    keys(&s["definitions"], &mut all);
    for k in &all {
        assert!(
            !k.contains("class") && !k.contains("graded") && !k.starts_with("hop_"),
            "{k} in a one-class summary"
        );
    }
    let head = |t: &str| {
        let text = std::fs::read_to_string(out.join(format!("{t}.csv"))).unwrap();
        text.lines().next().unwrap().to_string()
    };
    assert_eq!(
        head("lives"),
        "stage,log,particle,t_entrained_s,t_deposited_s,residence_s,step_length_d,bed_contacts,shorter_than_one_saltation"
    );
    assert_eq!(
        head("saltations"),
        "stage,log,particle,t_start_s,t_end_s,duration_s,length_d,height_d,ended_in_stop,started_after_stop,collisions"
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        !stdout.contains("class") && !stdout.contains("counters"),
        "{stdout}"
    );
    // --by class refuses it
    let o = run_in(
        dir.path(),
        &["analyse", "x.mcap", "--by", "class", "-o", "c"],
    );
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--by class"));
}

#[test]
fn a_coupled_graded_log_gives_w_star_at_the_wall_stress_beside_the_nominal() {
    let dir = TempDir::new().unwrap();
    record_ok(
        dir.path(),
        &[
            "--preset",
            "graded",
            "--set",
            "flow.coupling=two-way",
            "--set",
            "spt.duration=2",
            "--set",
            "mpt.duration=4",
            "-o",
            "c.mcap",
        ],
    );
    let (s, _) = analyse(dir.path(), "c.mcap", "c.analysis");
    let mpt = &s["logs"][0]["stages"]["mpt"];
    let g = &mpt["graded"];
    let config = &s["logs"][0]["config"];
    let f = |v: &Value, k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"));
    let u_star = f(&config["flow"], "shear_velocity");
    // τ_w/(ρu*²) is the flow summary's share: u_c = u*·sqrt(share)
    let share = f(&mpt["flow"], "tau_wall_share");
    let u_c = f(g, "u_star_coupled");
    close(u_c, u_star * share.sqrt(), 1e-12, "sqrt(τ_w/ρ)");
    assert!(u_c < u_star, "the grains take part of the stress");
    let material = Material::new(
        f(&config["fluid"], "density"),
        f(&config["particle"], "density_ratio"),
        f(&config["fluid"], "gravity"),
    )
    .unwrap();
    for c in g["classes"].as_array().unwrap() {
        let w = model_w_star(f(c, "q"), f(c, "fraction"), u_c, &material);
        close(f(c, "w_star_coupled"), w, 1e-12, "coupled W_i*");
        // the same q over a smaller u*³ (a class that did not move: 0)
        if f(c, "q") > 0.0 {
            assert!(f(c, "w_star_coupled") > f(c, "w_star"), "{c}");
        }
        assert!(f(c, "wc_phi_coupled") < f(c, "wc_phi"));
    }
    let rows = csv(&dir.path().join("c.analysis/classes.csv"));
    close(
        rows[0]["u_star_coupled_m_s"].parse().unwrap(),
        u_c,
        1e-12,
        "table u*_coupled",
    );
}

#[test]
fn by_class_gives_each_class_the_one_class_analysis_in_its_own_diameter() {
    let dir = TempDir::new().unwrap();
    record_ok(
        dir.path(),
        &[
            "--preset",
            "graded",
            "--set",
            "spt.duration=2",
            "--set",
            "mpt.duration=6",
            "-o",
            "g.mcap",
        ],
    );
    // the mixture's analysis (with its figures), and the one per class
    let (s, _) = analyse(dir.path(), "g.mcap", "mix");
    let o = run_in(
        dir.path(),
        &[
            "analyse",
            "g.mcap",
            "--skip",
            &SKIP.to_string(),
            "-o",
            "mixpng",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "graded_w_star",
        "graded_shares",
        "graded_existence_probability",
    ] {
        let png = std::fs::read(dir.path().join("mixpng").join(format!("{f}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000, "{f}");
    }
    let g = &s["logs"][0]["stages"]["mpt"]["graded"];
    let o = run_in(
        dir.path(),
        &[
            "analyse",
            "g.mcap",
            "--skip",
            &SKIP.to_string(),
            "--plots",
            "png",
            "--by",
            "class",
            "-o",
            "byc",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let num = |v: &Value, k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"));
    let mut dirs: Vec<String> = std::fs::read_dir(dir.path().join("byc"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    dirs.sort();
    assert_eq!(dirs, ["class-0-d0.002", "class-1-d0.008"]);
    for (i, name) in dirs.iter().enumerate() {
        let sub = dir.path().join("byc").join(name);
        let c: Value =
            serde_json::from_str(&std::fs::read_to_string(sub.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(c["options"]["class"], i);
        assert!(c["definitions"]["by_class"].is_string());
        let stages = c["logs"][0]["stages"].as_object().unwrap();
        assert_eq!(stages.keys().collect::<Vec<_>>(), ["mpt"], "MPT only");
        let m = &stages["mpt"];
        assert!(m.get("graded").is_none(), "a one-class analysis");
        let k = &g["classes"][i];
        // the class's own N, q, exchange and hops, now as the log's
        close(num(m, "n_particles"), num(k, "n_mean"), 1e-12, "N_i");
        close(num(m, "q"), num(k, "q"), 1e-12, "q_i");
        let x = &m["exchange"];
        close(
            num(x, "blocked_fraction"),
            num(k, "blocked_fraction"),
            1e-12,
            "blocked fraction",
        );
        close(
            num(&x["residence_s"], "mean"),
            num(k, "residence_mean_s"),
            1e-12,
            "residence",
        );
        close(
            num(&x["step_length_d"], "mean"),
            num(k, "step_length_mean_d"),
            1e-12,
            "step length in d_i",
        );
        assert_eq!(m["saltations"], k["hop_count"]);
        assert_eq!(m["impacts"], k["impacts"]);
        close(
            num(&m["saltation_length_d"], "mean"),
            num(k, "hop_length_mean_d"),
            1e-9,
            "hop length in d_i",
        );
        close(
            num(&m["saltation_height_d"], "mean"),
            num(k, "hop_height_mean_d"),
            1e-9,
            "hop height above a mean-size crest in d_i",
        );
        // heights in d_i: the class's mean sample height × d_i is the same
        // height in metres for every class
        let d_i = num(k, "diameter_m");
        let h = num(m, "mean_height_d") * d_i;
        assert!(h > 0.5 * d_i && h < 0.1, "mean height {h} m");
        assert!(sub.join("fig10_existence_probability.png").exists());
        assert!(sub.join("profile.csv").exists() && !sub.join("classes.csv").exists());
        // the collisions are the class's own pair
        let pair = g["collisions_by_pair"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["i"] == i && p["j"] == i)
            .unwrap();
        assert_eq!(m["collisions"], pair["count"]);
    }
    // a one-class log is refused, naming the flag; so is the SPT stage
    record_ok(
        dir.path(),
        &[
            "--preset",
            "paper",
            "--set",
            "spt.duration=1",
            "--set",
            "mpt.duration=1",
            "-o",
            "p.mcap",
        ],
    );
    for (log, extra, want) in [
        ("p.mcap", None, "no bedload.grains record"),
        ("g.mcap", Some("spt"), "MPT stage only"),
    ] {
        let mut args = vec!["analyse", log, "--by", "class", "-o", "bad"];
        if let Some(s) = extra {
            args.extend(["--stage", s]);
        }
        let o = run_in(dir.path(), &args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{log}: {err}");
        assert!(err.contains("--by class") && err.contains(want), "{err}");
    }
    assert!(!dir.path().join("bad").exists());
}

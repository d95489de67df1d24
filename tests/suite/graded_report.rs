//! The graded-sediment validation report (analysis/graded): its plan, and a
//! slice of it run end to end.

use std::collections::{BTreeMap, BTreeSet};

/// The report's plan (analysis/graded/plan.toml): the bimodal bed at the
/// reference's row, and four mixtures × four stresses × both hiding options,
/// 3 seeds; every entry validates, writes no viewer channels, keeps the
/// sizing's τ* at u*²/((s − 1)·g·d_m), and the mixtures have sand below
/// 2 mm and three or more classes.
#[test]
fn the_graded_report_plan_parses_and_every_entry_validates() {
    use bedload::config::{ExchangeMode, HidingModel};
    let path = super::common::repo_file("analysis/graded/plan.toml");
    let plan = bedload::sweep::load_plan(&path).expect("plan");
    assert_eq!(plan.preset, "graded");
    assert_eq!(plan.seeds, vec![1, 2, 3]);
    let dir = tempfile::TempDir::new().unwrap();
    let entries = bedload::sweep::entries(&plan, &path, dir.path()).expect("every entry validates");
    assert_eq!(entries.len(), (1 + 4 * 4 * 2) * 3);
    let mut stresses: BTreeMap<String, BTreeSet<u64>> = BTreeMap::new();
    for e in &entries {
        let c = &e.config;
        assert!(
            !c.log.scene,
            "{}: the report writes no viewer channels",
            e.case
        );
        assert_eq!(c.mpt.duration, 120.0, "{}", e.case);
        assert_eq!(c.bed.exchange, ExchangeMode::Rate);
        let sed = c.sediment.as_ref().expect("a graded case");
        let d_m = sed.mean_diameter();
        assert!(
            (c.particle.diameter - d_m).abs() <= 1e-12 * d_m,
            "{}",
            e.case
        );
        let s = c.particle.density_ratio;
        let tau = c.flow.shear_velocity.powi(2) / ((s - 1.0) * c.fluid.gravity * d_m);
        assert!(
            (c.sizing.tau_star - tau).abs() <= 1e-5 * tau,
            "{}: τ* {} against u*²/((s − 1)·g·d_m) = {tau}",
            e.case,
            c.sizing.tau_star
        );
        if e.case == "bimodal" {
            let d: Vec<f64> = sed.classes.iter().map(|k| k.diameter).collect();
            assert_eq!(d, vec![0.002, 0.008]);
            assert_eq!(c.flow.shear_velocity, 0.116);
            assert_eq!(c.sizing.length, Some(0.2));
            assert_eq!(sed.hiding, HidingModel::Egiazaroff);
            continue;
        }
        assert!(sed.classes.len() >= 3, "{}", e.case);
        let sand: f64 = sed
            .fractions()
            .iter()
            .zip(&sed.classes)
            .filter(|(_, k)| k.diameter < 0.002)
            .map(|(f, _)| f)
            .sum();
        assert!(
            (0.1 - 1e-9..=0.35 + 1e-9).contains(&sand),
            "{}: sand {sand}",
            e.case
        );
        let hiding = match sed.hiding {
            HidingModel::Egiazaroff => "egiazaroff",
            HidingModel::None => "none",
        };
        assert!(e.case.ends_with(hiding), "{}", e.case);
        let mix = e.case.split('-').next().unwrap().to_string();
        stresses
            .entry(mix)
            .or_default()
            .insert((c.flow.shear_velocity * 1e6).round() as u64);
    }
    // four stresses per mixture, increasing u* (τ/τ_rm = 1, 2, 3, 4 of the mixture's τ_rm)
    assert_eq!(stresses.len(), 4);
    for (mix, u) in &stresses {
        let u: Vec<f64> = u.iter().map(|&x| x as f64 * 1e-6).collect();
        assert_eq!(u.len(), 4, "{mix}: {u:?}");
        for (k, x) in u.iter().enumerate() {
            let ratio = (x / u[0]).powi(2);
            assert!(
                (ratio - (k + 1) as f64).abs() < 2e-3,
                "{mix}: τ ratios {u:?}"
            );
        }
    }
}

/// One field of a CSV row by its header.
fn field<'a>(header: &[&str], row: &'a [&'a str], name: &str) -> &'a str {
    let i = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    row[i]
}

/// A one-mixture, one-seed slice with the bimodal bed, end to end, short:
/// the script runs the sweep, analyses it by case and writes the tables and
/// the report, whose values and verdicts follow from the analyser's.
#[test]
fn a_graded_report_slice_runs_end_to_end() {
    let dir = tempfile::TempDir::new().unwrap();
    let work = dir.path().join("work");
    let out = dir.path().join("out");
    let report = dir.path().join("REPORT.md");
    let case = "s35-t4-none";
    let status = std::process::Command::new(super::interop::python())
        .arg(super::common::repo_file("analysis/graded/reproduce.py"))
        .arg("--bedload")
        .arg(super::common::bin())
        .arg("--work")
        .arg(&work)
        .arg("--out")
        .arg(&out)
        .arg("--report")
        .arg(&report)
        .args([
            "--cases",
            &format!("bimodal,{case}"),
            "--seeds",
            "1",
            "--set",
            "spt.duration=5",
            "--set",
            "mpt.duration=25",
            "--skip",
            "5",
        ])
        .output()
        .expect("python3");
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&status.stdout),
        String::from_utf8_lossy(&status.stderr)
    );
    assert!(status.status.success(), "{text}");

    // the class table is the analyser's summary, class by class
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(work.join("analysis").join(case).join("summary.json")).unwrap(),
    )
    .unwrap();
    let graded = &summary["logs"][0]["stages"]["mpt"]["graded"];
    let classes = std::fs::read_to_string(out.join("classes.csv")).unwrap();
    let mut lines = classes.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[0] == case)
        .collect();
    let n = graded["classes"].as_array().unwrap().len();
    assert_eq!(rows.len(), n, "{classes}");
    assert!(n >= 3);
    let num = |r: &[&str], k: &str| -> f64 { field(&header, r, k).parse().unwrap() };
    let mut moved = 0;
    for (i, r) in rows.iter().enumerate() {
        let c = &graded["classes"][i];
        for (col, key) in [
            ("w_star", "w_star"),
            ("wc_w_star", "wc_w_star"),
            ("wc_phi", "wc_phi"),
            ("fraction", "fraction"),
            ("n_mean", "n_mean"),
        ] {
            assert_eq!(num(r, col), c[key].as_f64().unwrap(), "class {i} {col}");
        }
        assert_eq!(
            num(r, "tau_over_tau_rm"),
            graded["tau_over_tau_rm"].as_f64().unwrap()
        );
        if num(r, "w_star") > 0.0 {
            moved += 1;
        }
    }
    assert!(
        moved > 0,
        "sand at τ/τ_rm ≈ 4 without hiding moves:\n{classes}"
    );

    // the verdict line follows from the equal-mobility ratio of mixtures.csv
    let mixtures = std::fs::read_to_string(out.join("mixtures.csv")).unwrap();
    let mut lines = mixtures.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let row: Vec<&str> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .find(|r| r[0] == case)
        .unwrap_or_else(|| panic!("no {case} in mixtures.csv:\n{mixtures}"));
    let emr: f64 = field(&header, &row, "equal_mobility_ratio")
        .parse()
        .unwrap();
    assert_eq!(emr, graded["equal_mobility_ratio"].as_f64().unwrap());
    let label = if emr >= 0.8 {
        "near equal mobility"
    } else if emr < 0.5 {
        "strongly size-selective"
    } else {
        "size-selective"
    };
    assert_eq!(field(&header, &row, "verdict"), label);
    let md = std::fs::read_to_string(&report).unwrap();
    let verdict = md
        .lines()
        .find(|l| l.starts_with("- verdict s35 τ/τ_rm = ") && l.contains("`none`"))
        .unwrap_or_else(|| panic!("no verdict line for {case}:\n{md}"));
    assert!(
        verdict.contains(&format!("`none`: {label} (equal-mobility ratio ")),
        "{verdict}"
    );
    assert!(verdict.contains("W_i*/W*(W&C)"), "{verdict}");
    assert!(md.contains("| s35 | "), "the overview table:\n{md}");

    // the bimodal table: one row per reference quantity, with this seed's value
    let n_total = summary_of(&work, "bimodal")["logs"][0]["stages"]["mpt"]["exchange"]["n_mean"]
        .as_f64()
        .unwrap();
    let logs = std::fs::read_to_string(out.join("logs.csv")).unwrap();
    let line = logs
        .lines()
        .find(|l| l.starts_with("bimodal,1,,n_total,"))
        .unwrap_or_else(|| panic!("no bimodal n_total in logs.csv"));
    let v: f64 = line.rsplit(',').next().unwrap().parse().unwrap();
    assert_eq!(v, n_total);
    for q in [
        "| ⟨N⟩ | 54–56 | ",
        "| W_i* of the fines | 9.9–10.2 | ",
        "| equal-mobility ratio | 0.5–0.55 | ",
    ] {
        assert!(md.contains(q), "no row {q}:\n{md}");
    }
    assert!(
        md.contains("compared quantities agree within the seed spread"),
        "{md}"
    );
    assert!(out.join("s35-mobility.svg").exists());
}

fn summary_of(work: &std::path::Path, case: &str) -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(work.join("analysis").join(case).join("summary.json")).unwrap(),
    )
    .unwrap()
}

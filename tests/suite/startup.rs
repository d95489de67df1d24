//! An interruptible, bounded start-up: the phases between the SPT
//! stage and the first MPT step — sizing, the placement of the grains, the
//! clear-water state of a coupled column — end promptly or honour SIGTERM,
//! SIGINT and SIGHUP as the steps do, and the file is finished.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use tempfile::TempDir;

use super::common::bin;

/// `bedload record --quiet` with `sets` in `dir`, stderr piped.
fn start(dir: &Path, sets: &[&str]) -> Child {
    let mut args = vec!["record", "--quiet", "-o", "run.mcap"];
    for s in sets {
        args.extend(["--set", s]);
    }
    Command::new(bin())
        .args(&args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Send `signal` after `after`, then wait up to a minute (a run that does
/// not honour it is killed and the test fails); exit code and stderr.
fn signal_and_wait(mut child: Child, signal: &str, after: Duration) -> (Option<i32>, String) {
    std::thread::sleep(after);
    let st = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let sent = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if sent.elapsed() > Duration::from_secs(60) {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("SIG{signal} not honoured within 60 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    eprintln!(
        "SIG{signal}: the recorder exited {:.3} s after the signal",
        sent.elapsed().as_secs_f64()
    );
    let out = child.wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// The file is finished (summary readable) and says it did not complete.
fn finished_and_incomplete(dir: &Path) {
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("summary written");
    let end = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == "bedload.end")
        .expect("bedload.end");
    assert_eq!(
        mcap::read::metadata(&bytes, end).unwrap().metadata["completed"],
        "false"
    );
}

/// The MPT time in "stopped in the MPT stage at t = T s".
fn mpt_stop_time(err: &str) -> f64 {
    let at = err
        .find("stopped in the MPT stage at t = ")
        .unwrap_or_else(|| panic!("not stopped in MPT: {err}"));
    let rest = &err[at + "stopped in the MPT stage at t = ".len()..];
    rest[..rest.find(' ').unwrap()].parse().unwrap()
}

#[test]
fn a_coupled_run_at_2000_cells_per_d_starts_at_once_and_stops_on_sigterm() {
    // 30,183 cells, one update per step: the clear-water start marched
    // (MODEL §12's procedure) took over 300 s here and ignored SIGTERM; it
    // is solved directly now, so 4 s after the start the MPT stage is
    // stepping, and SIGTERM stops it there
    let dir = TempDir::new().unwrap();
    let child = start(
        dir.path(),
        &[
            "flow.coupling=two-way",
            "flow.cells_per_d=2000",
            "flow.fluid_every=1",
            "log.flow_every=1000",
            "log.scene=false",
            "spt.duration=1",
            "mpt.duration=100000",
        ],
    );
    let (code, err) = signal_and_wait(child, "TERM", Duration::from_secs(4));
    assert_eq!(code, Some(143), "{err}");
    assert!(err.contains("interrupted by SIGTERM"), "{err}");
    let t = mpt_stop_time(&err);
    assert!(t > 0.0, "no MPT step in 4 s: {err}");
    finished_and_incomplete(dir.path());
}

#[test]
fn the_placement_of_a_crowded_volume_honours_sigterm_sigint_and_sighup() {
    // 40,000 grains in 10,000 bed spacings (the most validation allows):
    // the placement runs towards its 10,000·N draws (minutes) before it
    // would call the volume too crowded; each signal stops it within a few
    // thousand draws, the run exits as for a stop in a stage, the file is
    // finished
    for (signal, code) in [("TERM", 143), ("INT", 130), ("HUP", 129)] {
        let dir = TempDir::new().unwrap();
        let child = start(
            dir.path(),
            &[
                "sizing.n_particles=40000",
                "sizing.length=40",
                "log.scene=false",
                "spt.duration=1",
            ],
        );
        let (code_got, err) = signal_and_wait(child, signal, Duration::from_secs(3));
        assert_eq!(code_got, Some(code), "{err}");
        assert!(
            err.contains(&format!("interrupted by SIG{signal}")),
            "{err}"
        );
        assert_eq!(mpt_stop_time(&err), 0.0, "{err}");
        finished_and_incomplete(dir.path());
    }
}

//! CI's short fuzzing pass: every target for 2 s with a fixed seed (the same inputs each run,
//! as many as the machine gets through), in the memory-capped worker. Any finding fails.

use std::process::Command;

#[test]
fn every_target_survives_a_short_seeded_run() {
    let out = tempfile::tempdir().unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["fuzz", "all", "--seconds", "2", "--seed", "1", "--out"])
        .arg(out.path())
        .output()
        .expect("run xtask fuzz");
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "findings:\n{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    for t in ibl_tests::loaders::TARGETS {
        let row = stdout
            .lines()
            .find(|l| l.split_whitespace().next() == Some(t.name))
            .unwrap_or_else(|| panic!("no row for {}:\n{stdout}", t.name));
        let execs: u64 = row.split_whitespace().nth(1).unwrap().parse().unwrap();
        // The seeds alone are two executions; a working mutator adds many more.
        assert!(execs > 10, "{}: only {execs} executions:\n{stdout}", t.name);
    }
}

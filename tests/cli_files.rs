//! The files and streams of the command line, through the built binary: outputs are
//! regular files or new directories only, a failed run leaves no output, a closed stdout
//! ends the run quietly, and over-deep or oversized config files are refused fast.

use std::io::{Read, Write};
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

#[path = "common/session.rs"]
mod session;

use leg_dh::bag::{read_topic, BagWriter, PoseStamped};
use leg_dh::sim::{simulate, SimOptions};

const BIN: &str = env!("CARGO_BIN_EXE_leg_dh");

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("leg_dh_cli_files_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn leg_dh(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn names(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn mkfifo(path: &Path) {
    let ok = Command::new("mkfifo").arg(path).status().unwrap().success();
    assert!(ok, "mkfifo {}", path.display());
}

fn is_fifo(path: &Path) -> bool {
    std::fs::symlink_metadata(path)
        .map(|m| m.file_type().is_fifo())
        .unwrap_or(false)
}

#[test]
fn simulate_refuses_a_fifo_and_a_symlink_to_a_device() {
    // Before, the bag was written beside the FIFO and renamed over it, replacing it (as
    // /dev/full or /dev/null would be replaced when run as root).
    let d = tmp("sim_special");
    let fifo = d.join("s.mcap");
    mkfifo(&fifo);
    let o = leg_dh(&[
        "simulate",
        "--duration",
        "0.1",
        "--out",
        fifo.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("is a FIFO"), "{}", stderr(&o));
    assert!(is_fifo(&fifo), "the FIFO was replaced");
    assert_eq!(names(&d), ["s.mcap"]);

    let link = d.join("null.mcap");
    std::os::unix::fs::symlink("/dev/null", &link).unwrap();
    let o = leg_dh(&[
        "simulate",
        "--duration",
        "0.1",
        "--out",
        link.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("is a symlink to /dev/null, a character device"),
        "{}",
        stderr(&o)
    );
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(names(&d), ["null.mcap", "s.mcap"]);
}

#[test]
fn simulate_refuses_a_special_parameter_file_and_writes_no_bag() {
    let d = tmp("sim_yaml");
    mkfifo(&d.join("s.yaml"));
    let bag = d.join("s.mcap");
    let o = leg_dh(&[
        "simulate",
        "--duration",
        "0.1",
        "--out",
        bag.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("s.yaml: is a FIFO"), "{}", stderr(&o));
    assert_eq!(names(&d), ["s.yaml"]);
}

#[test]
fn simulate_replaces_a_regular_file_through_a_symlink() {
    let d = tmp("sim_link");
    std::fs::write(d.join("real.mcap"), "old").unwrap();
    std::os::unix::fs::symlink("real.mcap", d.join("link.mcap")).unwrap();
    let link = d.join("link.mcap");
    let o = leg_dh(&[
        "simulate",
        "--duration",
        "0.1",
        "--out",
        link.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    // 0.1 s at 120 Hz: 12 poses per body, read back through the link.
    let poses = read_topic::<PoseStamped>(&link, "/tracking/pelvis").unwrap();
    assert_eq!(poses.len(), 12);
    assert_eq!(names(&d), ["link.mcap", "link.yaml", "real.mcap"]);
}

#[test]
fn simulate_refuses_stamps_that_cannot_strictly_increase() {
    let d = tmp("sim_rate");
    let bag = d.join("s.mcap");
    let bag = bag.to_str().unwrap();
    let o = leg_dh(&[
        "simulate",
        "--rate",
        "1e12",
        "--duration",
        "1e-9",
        "--out",
        bag,
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--rate: 1000000000000 Hz is above"),
        "{}",
        stderr(&o)
    );
    // 2 samples 1e18 s apart: the second stamp overflows the ROS 2 header's int32 seconds.
    let o = leg_dh(&[
        "simulate",
        "--rate",
        "1e-18",
        "--duration",
        "2e18",
        "--out",
        bag,
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("--duration: 2 samples"),
        "{}",
        stderr(&o)
    );
    assert!(names(&d).is_empty());
}

#[test]
fn replay_that_fails_after_its_rows_leaves_no_output() {
    // Tracking topics the replay measures, then a ground-truth topic of the wrong type:
    // the failure comes after the rows (and, before, after errors.csv was written).
    let d = tmp("replay_truth");
    let (good, config) = session::simulated(&d);
    let bag = d.join("bad_truth.mcap");
    let mut w = BagWriter::create(&bag).unwrap();
    for topic in ["/tracking/pelvis", "/tracking/femur", "/tracking/tibia"] {
        let t = w.add_topic::<PoseStamped>(topic).unwrap();
        for m in read_topic::<PoseStamped>(&good, topic).unwrap() {
            w.write(t, m.log_time_ns, &m.message).unwrap();
        }
    }
    let t = w
        .add_topic::<PoseStamped>(leg_dh::cli::replay::TRUTH_TOPIC)
        .unwrap();
    let m = &read_topic::<PoseStamped>(&good, "/tracking/pelvis").unwrap()[0];
    w.write(t, m.log_time_ns, &m.message).unwrap();
    w.finish().unwrap();

    let out = d.join("out");
    let o = leg_dh(&[
        "replay",
        bag.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("JointState"), "{}", stderr(&o));
    assert!(!out.exists(), "{:?}", names(&out));
    assert_eq!(names(&d), ["bad_truth.mcap", "s.mcap", "s.yaml"]);

    // Into an existing directory: its old files stay as they were.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("errors.csv"), "old").unwrap();
    let o = leg_dh(&[
        "replay",
        bag.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(names(&out), ["errors.csv"]);
    assert_eq!(
        std::fs::read_to_string(out.join("errors.csv")).unwrap(),
        "old"
    );
}

#[test]
fn replay_refuses_an_output_it_cannot_write_before_writing_any() {
    let d = tmp("replay_dir");
    let (bag, config) = session::simulated(&d);
    let out = d.join("out");
    std::fs::create_dir_all(out.join("figure7_workspace.svg")).unwrap();
    mkfifo(&out.join("summary.json"));
    let args = |out: &Path| {
        vec![
            "replay".to_owned(),
            bag.display().to_string(),
            "--config".into(),
            config.display().to_string(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let run = |a: Vec<String>| {
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        leg_dh(&a)
    };
    let o = run(args(&out));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("summary.json: is a FIFO"),
        "{}",
        stderr(&o)
    );
    assert!(is_fifo(&out.join("summary.json")));
    std::fs::remove_file(out.join("summary.json")).unwrap();
    let o = run(args(&out));
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("figure7_workspace.svg: is a directory, not a file"),
        "{}",
        stderr(&o)
    );
    // Before, errors.csv and summary.json were written before the figure failed.
    assert_eq!(names(&out), ["figure7_workspace.svg"]);
    // With --no-plots the figures are not outputs, and the run succeeds.
    let mut a = args(&out);
    a.push("--no-plots".into());
    let o = run(a);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        names(&out),
        ["errors.csv", "figure7_workspace.svg", "summary.json"]
    );
    // A file given as the output directory is refused.
    let plain = d.join("plain");
    std::fs::write(&plain, "").unwrap();
    let o = run(args(&plain));
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("is a file, not a directory"),
        "{}",
        stderr(&o)
    );
    // The bag as the output directory is refused as the input it is.
    let o = run(args(&bag));
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("would write over the bag"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn calibrate_refuses_a_device_output_and_leaves_it() {
    let d = tmp("calibrate_dev");
    let (bag, config) = session::simulated(&d);
    let link = d.join("patient.yaml");
    std::os::unix::fs::symlink("/dev/full", &link).unwrap();
    let o = leg_dh(&[
        "calibrate",
        bag.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
        "-o",
        link.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("symlink to /dev/full, a character device"),
        "{}",
        stderr(&o)
    );
    assert_eq!(names(&d), ["patient.yaml", "s.mcap", "s.yaml"]);
}

/// Runs `leg_dh ARGS` with `input` on stdin and a stdout the reader closes after one
/// line, as `| head -1` does; the exit status and stderr.
fn closed_after_one_line(args: &[&str], input: &[u8]) -> (Option<i32>, String, String) {
    let mut child = Command::new(BIN)
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let input = input.to_vec();
    // Fed from a thread: fk may stop reading once stdout is gone.
    let feeder = std::thread::spawn(move || {
        let _ = stdin.write_all(&input);
    });
    let mut stdout = child.stdout.take().unwrap();
    let mut first = Vec::new();
    let mut byte = [0u8; 1];
    while stdout.read(&mut byte).unwrap() == 1 && byte[0] != b'\n' {
        first.push(byte[0]);
    }
    drop(stdout);
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let status = child.wait().unwrap();
    feeder.join().unwrap();
    (status.code(), String::from_utf8(first).unwrap(), err)
}

#[test]
fn fk_ends_quietly_when_stdout_is_closed() {
    // Enough lines to fill any pipe buffer after the reader is gone.
    let input = "0 0 0 0 0 0 0 0 0 0\n".repeat(20_000);
    let (code, first, err) = closed_after_one_line(&["fk"], input.as_bytes());
    assert!(first.starts_with("{\"line\":1,"), "{first}");
    assert_eq!(code, Some(0), "{err}");
    assert!(!err.contains("Error") && !err.contains("panicked"), "{err}");
}

#[test]
fn calibrate_ends_quietly_when_stdout_is_closed_and_its_file_is_written() {
    let d = tmp("calibrate_pipe");
    let bag = d.join("s.mcap");
    simulate(
        SimOptions {
            duration: 120.0,
            ..SimOptions::default()
        },
        &bag,
    )
    .unwrap();
    let out = d.join("patient.yaml");
    let (code, first, err) = closed_after_one_line(
        &[
            "calibrate",
            bag.to_str().unwrap(),
            "--config",
            d.join("s.yaml").to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ],
        b"",
    );
    assert!(first.starts_with("hip center (SCoRE)"), "{first}");
    assert_eq!(code, Some(0), "{err}");
    assert!(!err.contains("Error") && !err.contains("panicked"), "{err}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("ros__parameters:"));
}

#[test]
fn deeply_nested_and_oversized_configs_are_refused_naming_the_limit() {
    let d = tmp("deep");
    let deep = d.join("deep.yaml");
    // 170,000 levels (680 KB): before, over two minutes in the YAML parser.
    std::fs::write(&deep, "{a: ".repeat(170_000)).unwrap();
    let o = leg_dh(&["fk", "--config", deep.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("'{'/'[' nested deeper than 20 levels at line 1, column 81"),
        "{}",
        stderr(&o)
    );
    let big = d.join("big.yaml");
    std::fs::write(&big, "#".repeat(2 << 20)).unwrap();
    for cmd in ["fk", "params"] {
        let o = leg_dh(&[cmd, "--config", big.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(1));
        assert!(
            stderr(&o).contains("is larger than 1048576 bytes"),
            "{}",
            stderr(&o)
        );
    }
    // A device is read no further than the limit.
    let o = leg_dh(&["params", "--config", "/dev/zero"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("/dev/zero is larger than"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_missing_file_is_one_line_that_states_the_os_reason_once() {
    for args in [
        &["fk", "--config", "/nonexistent/leg.yaml"][..],
        &[
            "replay",
            "/nonexistent/session.mcap",
            "--out",
            "/nonexistent/out",
        ][..],
    ] {
        let out = leg_dh(args);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("Error: ")).collect();
        assert_eq!(lines.len(), 1, "{args:?}: {err}");
        assert_eq!(
            lines[0].matches("No such file or directory").count(),
            1,
            "{}",
            lines[0]
        );
        assert!(lines[0].contains("/nonexistent/"), "{}", lines[0]);
    }
}

// --- outputs that are inputs ---

/// The bytes of each file, to show afterwards that a refused run left them as they were.
fn snapshot(files: &[&Path]) -> Vec<(PathBuf, Vec<u8>)> {
    files
        .iter()
        .map(|f| (f.to_path_buf(), std::fs::read(f).unwrap()))
        .collect()
}

fn assert_unchanged(before: &[(PathBuf, Vec<u8>)]) {
    for (f, bytes) in before {
        assert!(
            std::fs::read(f).unwrap() == *bytes,
            "{} was changed",
            f.display()
        );
    }
}

/// Runs `leg_dh` and checks it was refused, naming both the output and the input.
fn refused_naming(args: &[&str], output: &str, input: &str) -> String {
    let o = leg_dh(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
    assert!(
        e.contains(output) && e.contains(input) && e.contains("nothing was written"),
        "{args:?}: {e}"
    );
    e
}

#[test]
fn calibrate_refuses_an_output_that_is_one_of_its_inputs() {
    // Unguarded, `-o s.mcap` would replace the recording with the calibrated parameter file.
    let d = tmp("calibrate_self");
    let (bag, config) = session::simulated(&d);
    std::os::unix::fs::symlink("s.mcap", d.join("link.yaml")).unwrap();
    std::fs::hard_link(&config, d.join("hard.yaml")).unwrap();
    let before = snapshot(&[&bag, &config]);
    let (b, c) = (bag.to_str().unwrap(), config.to_str().unwrap());
    for (out, input) in [
        (bag.clone(), "the bag"),
        (config.clone(), "--config"),
        (d.join("link.yaml"), "the bag"),
        (d.join("hard.yaml"), "--config"),
        // The same file through a directory that resolves back to d.
        (
            d.join("..").join(d.file_name().unwrap()).join("s.mcap"),
            "the bag",
        ),
    ] {
        let out = out.to_str().unwrap();
        let e = refused_naming(&["calibrate", b, "--config", c, "-o", out], out, input);
        assert!(e.contains("would write over"), "{e}");
        assert_unchanged(&before);
    }
    assert_eq!(names(&d), ["hard.yaml", "link.yaml", "s.mcap", "s.yaml"]);

    // The figure's place in --plots is an input.
    let plots = d.join("plots");
    std::fs::create_dir(&plots).unwrap();
    let figure = plots.join("knee_translations.svg");
    std::fs::copy(&config, &figure).unwrap();
    let before = snapshot(&[&figure]);
    let out = d.join("patient.yaml");
    let (f, p, o) = (
        figure.to_str().unwrap(),
        plots.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    refused_naming(
        &["calibrate", b, "--config", f, "-o", o, "--plots", p],
        "--plots",
        f,
    );
    assert_unchanged(&before);
    assert!(!out.exists());
}

#[test]
fn urdf_refuses_to_write_over_its_config_by_any_name() {
    let d = tmp("urdf_self");
    let config = d.join("c.yaml");
    std::fs::write(
        &config,
        "leg_dh:\n  ros__parameters:\n    patient: {femur_length: 0.45}\n",
    )
    .unwrap();
    std::os::unix::fs::symlink(&config, d.join("link.urdf")).unwrap();
    std::fs::create_dir(d.join("sub")).unwrap();
    let before = snapshot(&[&config]);
    let c = config.to_str().unwrap();
    for out in [
        config.clone(),
        d.join("link.urdf"),
        d.join("sub").join("..").join("c.yaml"),
    ] {
        let out = out.to_str().unwrap();
        refused_naming(&["urdf", "--config", c, "-o", out], out, c);
        assert_unchanged(&before);
    }
    // Through a symlinked --config too.
    let link = d.join("link.urdf");
    refused_naming(
        &["urdf", "--config", link.to_str().unwrap(), "-o", c],
        c,
        "--config",
    );
    assert_unchanged(&before);
    assert_eq!(names(&d), ["c.yaml", "link.urdf", "sub"]);
    // Another name is written as before.
    let o = leg_dh(&[
        "urdf",
        "--config",
        c,
        "-o",
        d.join("leg.urdf").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn replay_refuses_an_output_directory_that_is_or_holds_an_input() {
    let d = tmp("replay_self");
    let (bag, config) = session::simulated(&d);
    let b = bag.to_str().unwrap();
    // The config where summary.json goes, named directly and through a symlink.
    let out = d.join("out");
    std::fs::create_dir(&out).unwrap();
    let held = out.join("summary.json");
    std::fs::copy(&config, &held).unwrap();
    std::os::unix::fs::symlink("out", d.join("link")).unwrap();
    let before = snapshot(&[&bag, &held]);
    for dir in [out.clone(), d.join("link")] {
        for plots in [true, false] {
            let dir = dir.to_str().unwrap();
            let mut args = vec![
                "replay",
                b,
                "--config",
                held.to_str().unwrap(),
                "--out",
                dir,
            ];
            if !plots {
                args.push("--no-plots");
            }
            let e = refused_naming(&args, "summary.json", "--config");
            assert!(e.contains("would write over"), "{e}");
            assert_unchanged(&before);
            assert_eq!(names(&out), ["summary.json"]);
        }
    }
    // A rosbag2 directory as the output, or a directory inside it.
    let rosbag = d.join("rosbag");
    std::fs::create_dir(&rosbag).unwrap();
    std::fs::copy(&bag, rosbag.join("s_0.mcap")).unwrap();
    let before = snapshot(&[&rosbag.join("s_0.mcap")]);
    let r = rosbag.to_str().unwrap();
    let c = config.to_str().unwrap();
    refused_naming(&["replay", r, "--config", c, "--out", r], "is the bag", r);
    let inner = rosbag.join("replay");
    refused_naming(
        &["replay", r, "--config", c, "--out", inner.to_str().unwrap()],
        "lies inside the directory the bag",
        r,
    );
    assert_unchanged(&before);
    assert_eq!(names(&rosbag), ["s_0.mcap"]);
    // Beside the inputs, the run writes as before.
    let o = leg_dh(&[
        "replay",
        r,
        "--config",
        c,
        "--out",
        d.join("ok").to_str().unwrap(),
        "--no-plots",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn simulate_refuses_a_bag_and_parameter_file_that_are_one_file() {
    // Through a symlink, the bag would be renamed onto its own parameter file, or the
    // parameter file onto the bag.
    for (dir, real, link) in [
        ("sim_self", "s.yaml", "s.mcap"),
        ("sim_self_rev", "s.mcap", "s.yaml"),
    ] {
        let d = tmp(dir);
        let kept = d.join(real);
        std::fs::write(&kept, "kept\n").unwrap();
        std::os::unix::fs::symlink(real, d.join(link)).unwrap();
        let before = snapshot(&[&kept]);
        let bag = d.join("s.mcap");
        let args = [
            "simulate",
            "--duration",
            "0.1",
            "--out",
            bag.to_str().unwrap(),
        ];
        refused_naming(&args, "s.mcap", "s.yaml");
        assert_unchanged(&before);
        assert_eq!(names(&d), ["s.mcap", "s.yaml"]);
    }
}

/// Runs `leg_dh ARGS` with stdout appended to `file`, as `>> file` does.
fn stdout_into(args: &[&str], file: &Path) -> Output {
    let out = std::fs::OpenOptions::new().append(true).open(file).unwrap();
    Command::new(BIN)
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(Stdio::piped())
        .output()
        .unwrap()
}

#[test]
fn params_and_urdf_refuse_a_stdout_that_is_their_config() {
    // Unguarded, `params --config c.yaml >> c.yaml` would append a whole second parameter file.
    let d = tmp("stdout_self");
    let config = d.join("c.yaml");
    std::fs::write(
        &config,
        "leg_dh:\n  ros__parameters:\n    patient: {femur_length: 0.45}\n",
    )
    .unwrap();
    std::os::unix::fs::symlink("c.yaml", d.join("link.yaml")).unwrap();
    let before = snapshot(&[&config]);
    for name in ["c.yaml", "link.yaml"] {
        let c = d.join(name);
        let c = c.to_str().unwrap();
        for args in [
            vec!["params", "--config", c],
            vec!["params", "--markdown", "--config", c],
            vec!["urdf", "--config", c],
        ] {
            let o = stdout_into(&args, &config);
            let e = stderr(&o);
            assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
            assert!(
                e.contains("stdout") && e.contains(c) && e.contains("nothing was written"),
                "{args:?}: {e}"
            );
            assert_unchanged(&before);
        }
    }
    // Into another file, the dump is written as before.
    let other = d.join("dump.yaml");
    std::fs::write(&other, "").unwrap();
    let o = stdout_into(&["params", "--config", config.to_str().unwrap()], &other);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(&other)
        .unwrap()
        .contains("femur_length: 0.45"));
}

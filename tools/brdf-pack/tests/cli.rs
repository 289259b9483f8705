//! `brdf-pack` end to end: a MERL-format file generated from a known function round-trips to
//! the same values at bin centres; analytic packs evaluate like the model; malformed inputs
//! are clear errors.

use ibl_brdf::half_diff::from_half_diff;
use ibl_brdf::merl;
use ibl_brdf::phong::Phong;
use ibl_core::{Rgb, Vec3};
use std::path::Path;
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_brdf-pack"))
        .args(args)
        .env_remove("RUST_BACKTRACE")
        .output()
        .unwrap()
}

fn ok(args: &[&str]) -> String {
    let o = run(args);
    assert!(
        o.status.success(),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

fn fails(args: &[&str], needle: &str) {
    let o = run(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} should fail");
    assert!(err.contains(needle), "{args:?}: {err:?} lacks {needle:?}");
    assert!(!err.contains("panicked"), "{err}");
}

fn angles_deg(w: Vec3) -> String {
    let theta = (w.x.hypot(w.y) as f64).atan2(w.z as f64).to_degrees();
    let phi = (w.y as f64).atan2(w.x as f64).to_degrees();
    format!("{theta},{phi}")
}

fn eval(pack: &Path, wi: Vec3, wo: Vec3) -> Rgb {
    let out = ok(&[
        "eval",
        pack.to_str().unwrap(),
        "--wi",
        &angles_deg(wi),
        "--wo",
        &angles_deg(wo),
    ]);
    let v: Vec<f32> = out.split_whitespace().map(|x| x.parse().unwrap()).collect();
    assert_eq!(v.len(), 3, "{out}");
    Rgb::new(v[0], v[1], v[2])
}

/// Raw MERL value of bin (θh, θd, φd), channel c: a known function of the indices.
fn known(ih: usize, id: usize, ip: usize, c: usize) -> f64 {
    100.0 + 10.0 * ih as f64 + 3.0 * id as f64 + 0.5 * ip as f64 + 1000.0 * c as f64
}

fn known_raw() -> Vec<f64> {
    let mut raw = vec![0.0; 3 * merl::ENTRIES];
    for ih in 0..90 {
        for id in 0..90 {
            for ip in 0..180 {
                let i = ip + 180 * id + 16200 * ih;
                for c in 0..3 {
                    raw[c * merl::ENTRIES + i] = known(ih, id, ip, c);
                }
            }
        }
    }
    raw
}

#[test]
fn merl_round_trips_at_bin_centres() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("known.binary");
    merl::write_raw(&src, [90, 90, 180], &known_raw()).unwrap();
    let pack = dir.path().join("known.ibrdf");
    ok(&[
        "pack",
        src.to_str().unwrap(),
        pack.to_str().unwrap(),
        "--precision",
        "f32",
    ]);
    let info = ok(&["info", pack.to_str().unwrap()]);
    assert!(
        info.contains("layout: half-diff") && info.contains("90 × 90 × 180"),
        "{info}"
    );
    assert!(info.contains("no-data entries: 0"), "{info}");
    for (ih, id, ip) in [
        (0, 10, 5),
        (3, 40, 100),
        (20, 20, 0),
        (45, 7, 179),
        (60, 15, 90),
    ] {
        let (wi, wo) = from_half_diff(merl::bin_centre(ih, id, ip));
        if wi.z <= 0.01 || wo.z <= 0.01 {
            continue;
        }
        let got = eval(&pack, wi, wo);
        for c in 0..3 {
            let want = (known(ih, id, ip, c) * merl::SCALE[c]) as f32;
            assert!(
                (got[c] - want).abs() <= 1e-3 * want,
                "bin ({ih},{id},{ip}) channel {c}: {got} vs {want}"
            );
        }
    }
    // Resampled into the in/out layout, table nodes hold the MERL table's interpolated values.
    let inout = dir.path().join("known-inout.ibrdf");
    ok(&[
        "pack",
        src.to_str().unwrap(),
        inout.to_str().unwrap(),
        "--layout",
        "in-out",
        "--res",
        "45,90,45,1",
        "--precision",
        "f32",
    ]);
    let info = ok(&["info", inout.to_str().unwrap()]);
    assert!(
        info.contains("in-out (isotropic)") && info.contains("45 × 90 × 45 × 1"),
        "{info}"
    );
    let m = ibl_brdf::Tabulated::new(ibl_brdf::Table::HalfDiff(merl::read(&src).unwrap().table));
    let node = |k: usize, n: usize, full: f32| (k as f32 + 0.5) / n as f32 * full;
    for (ti, pi, to) in [(3, 10, 7), (20, 45, 30), (40, 89, 2)] {
        let d = |t: f32, p: f32| {
            let (t, p) = (t.to_radians(), p.to_radians());
            Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
        };
        let wi = d(node(ti, 45, 90.0), node(pi, 90, 360.0));
        let wo = d(node(to, 45, 90.0), 0.0);
        let (a, b) = (m.eval(wi, wo), eval(&inout, wi, wo));
        assert!(((a - b).abs() / a).max_element() < 1e-4, "{a} vs {b}");
    }
    // The library agrees with the CLI, and f16 packs within f16 precision.
    let pack16 = dir.path().join("known16.ibrdf");
    ok(&["pack", src.to_str().unwrap(), pack16.to_str().unwrap()]);
    let t = ibl_brdf::load_pack(&pack16).unwrap();
    let (wi, wo) = from_half_diff(merl::bin_centre(3, 40, 100));
    let want = (known(3, 40, 100, 1) * merl::SCALE[1]) as f32;
    assert!((t.eval(wi, wo).y - want).abs() <= 2e-3 * want);
}

#[test]
fn analytic_packs_evaluate_like_the_model() {
    let dir = tempfile::tempdir().unwrap();
    let pack = dir.path().join("phong.ibrdf");
    ok(&[
        "pack",
        pack.to_str().unwrap(),
        "--from",
        "phong",
        "--kd",
        "0.3,0.2,0.1",
        "--ks",
        "0.5,0.5,0.6",
        "--exponent",
        "10",
        "--res",
        "45,180,45,1",
        "--precision",
        "f32",
    ]);
    let p = Phong::new(Rgb::new(0.3, 0.2, 0.1), Rgb::new(0.5, 0.5, 0.6), 10.0);
    let d = |t: f32, ph: f32| {
        let (t, ph) = (t.to_radians(), ph.to_radians());
        Vec3::new(t.sin() * ph.cos(), t.sin() * ph.sin(), t.cos())
    };
    for (wi, wo) in [
        (d(30.0, 0.0), d(30.0, 180.0)),
        (d(10.0, 20.0), d(50.0, 300.0)),
    ] {
        let (a, b) = (p.eval(wi, wo), eval(&pack, wi, wo));
        assert!(((a - b).abs() / a).max_element() < 0.01, "{a} vs {b}");
    }
    let diffuse = dir.path().join("white.ibrdf");
    ok(&[
        "pack",
        diffuse.to_str().unwrap(),
        "--from",
        "diffuse",
        "--kd",
        "1,1,1",
        "--res",
        "4,8,4,1",
    ]);
    let info = ok(&["info", diffuse.to_str().unwrap()]);
    assert!(info.contains("albedo"), "{info}");
    let v = eval(&diffuse, d(40.0, 10.0), d(70.0, 200.0));
    assert!(
        (v - Rgb::splat(std::f32::consts::FRAC_1_PI))
            .abs()
            .max_element()
            < 1e-3
    );
}

#[test]
fn malformed_merl_files_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.ibrdf");
    let o = out.to_str().unwrap();
    let mut raw = known_raw();
    let bad_dims = dir.path().join("dims.binary");
    merl::write_raw(&bad_dims, [90, 90, 179], &raw[..3 * 90 * 90 * 179]).unwrap();
    fails(
        &["pack", bad_dims.to_str().unwrap(), o],
        "do not match 90×90×180",
    );
    let short = dir.path().join("short.binary");
    merl::write_raw(&short, [90, 90, 180], &raw[..1000]).unwrap();
    fails(&["pack", short.to_str().unwrap(), o], "truncated");
    let tiny = dir.path().join("tiny.binary");
    std::fs::write(&tiny, [1u8, 2, 3]).unwrap();
    fails(&["pack", tiny.to_str().unwrap(), o], "too short");
    raw[123_456] = f64::NAN;
    let nan = dir.path().join("nan.binary");
    merl::write_raw(&nan, [90, 90, 180], &raw).unwrap();
    fails(&["pack", nan.to_str().unwrap(), o], "nan.binary");
    fails(&["pack", nan.to_str().unwrap(), o], "is NaN");
    assert!(!out.exists());
    fails(
        &["pack", nan.to_str().unwrap(), nan.to_str().unwrap()],
        "refusing to overwrite",
    );
    fails(
        &["pack", o, "--from", "phong", "--kd", "1,1,1"],
        "--exponent",
    );
    fails(
        &[
            "pack",
            o,
            "--from",
            "phong",
            "--kd",
            "1,1",
            "--ks",
            "0,0,0",
            "--exponent",
            "3",
        ],
        "3 comma-separated",
    );
}

#[test]
fn corrupt_packs_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let pack = dir.path().join("p.ibrdf");
    let p = pack.to_str().unwrap();
    ok(&[
        "pack",
        p,
        "--from",
        "diffuse",
        "--kd",
        "0.5,0.5,0.5",
        "--res",
        "4,8,4,1",
    ]);
    let good = std::fs::read(&pack).unwrap();
    let args = |f: &Path| {
        vec![
            "eval".to_string(),
            f.to_str().unwrap().into(),
            "--wi".into(),
            "10,0".into(),
            "--wo".into(),
            "10,0".into(),
        ]
    };
    let check = |bytes: &[u8], needle: &str| {
        let f = dir.path().join("bad.ibrdf");
        std::fs::write(&f, bytes).unwrap();
        let a = args(&f);
        fails(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>(), needle);
    };
    let mut b = good.clone();
    let last = b.len() - 1;
    b[last] ^= 0x40;
    check(&b, "payload checksum mismatch");
    let mut b = good.clone();
    b[20] ^= 1;
    check(&b, "header checksum mismatch");
    check(&good[..good.len() - 7], "truncated");
    check(&good[..30], "shorter than the 64-byte header");
    let mut b = good.clone();
    b[0] = b'X';
    check(&b, "bad magic");
    // A header claiming a huge table (with a valid header checksum) is refused before any
    // allocation.
    let mut b = good.clone();
    b[16..20].copy_from_slice(&4000u32.to_le_bytes());
    b[20..24].copy_from_slice(&4000u32.to_le_bytes());
    b[24..28].copy_from_slice(&8u32.to_le_bytes());
    let crc = crc32(&b[..60]);
    b[60..64].copy_from_slice(&crc.to_le_bytes());
    check(&b, "exceed the limit");
}

/// CRC-32 (IEEE), bit by bit, independent of the crate under test.
fn crc32(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &byte in data {
        crc ^= byte as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// The shared real-world assets: `IBL_SHARED_ASSETS`, else `<repo>/../shared/assets`.
fn shared_asset(rel: &str) -> Option<std::path::PathBuf> {
    let root = std::env::var_os("IBL_SHARED_ASSETS")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/assets"));
    let p = root.join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!(
            "NOTICE: shared asset {} is absent; skipping the part of this test that needs it",
            p.display()
        );
        None
    }
}

/// Every (ωi, ωo) node of an in-out table of resolution `res`, in the order of its values.
fn in_out_nodes(res: [usize; 4]) -> Vec<(Vec3, Vec3)> {
    use ibl_brdf::InOutTable as T;
    use ibl_brdf::tabulated::direction;
    let mut nodes = Vec::new();
    for ti in 0..res[0] {
        for pi in 0..res[1] {
            let wi = direction(T::theta_node(ti, res[0]), T::phi_node(pi, res[1]));
            for to in 0..res[2] {
                for po in 0..res[3] {
                    nodes.push((
                        wi,
                        direction(T::theta_node(to, res[2]), T::phi_o_node(po, res[3])),
                    ));
                }
            }
        }
    }
    nodes
}

/// Packs a Cornell file as an in-out table of `res` ("a,b,c,d") at `precision`; returns the
/// table's values and nodes.
fn pack_cornell(
    src: &Path,
    out: &Path,
    res: [usize; 4],
    precision: &str,
) -> (Vec<Rgb>, Vec<(Vec3, Vec3)>) {
    let r = res.map(|x| x.to_string()).join(",");
    let (src, out_s) = (src.to_str().unwrap(), out.to_str().unwrap());
    ok(&[
        "pack",
        src,
        out_s,
        "--from",
        "cornell",
        "--res",
        &r,
        "--precision",
        precision,
    ]);
    let t = ibl_brdf::load_pack(out).unwrap();
    let ibl_brdf::Table::InOut(table) = t.table() else {
        panic!("a Cornell pack is an in-out table");
    };
    assert_eq!(table.res(), res);
    (table.values().to_vec(), in_out_nodes(res))
}

#[test]
fn a_constant_spectrum_packs_to_its_grey_everywhere() {
    // Scattered samples of one constant spectrum: the interpolant is that spectrum everywhere,
    // and a constant spectrum is grey of its own value (the conversion's white balance).
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("# synthetic\n4\n400 500 600 700\n");
    for k in 0..400 {
        let (ti, pi) = ((k % 20) as f64 * 0.078, (k / 20) as f64 * 0.31);
        let (to, po) = ((k % 7) as f64 * 0.22, (k % 11) as f64 * 0.57);
        text.push_str(&format!("{ti} {pi} {to} {po} 0.25 0.25 0.25 0.25\n"));
    }
    let src = dir.path().join("grey.brdf");
    std::fs::write(&src, text).unwrap();
    let (values, _) = pack_cornell(&src, &dir.path().join("grey.ibrdf"), [6, 8, 6, 1], "f32");
    assert_eq!(values.len(), 6 * 8 * 6);
    for v in values {
        assert!((v - Rgb::splat(0.25)).abs().max_element() < 1e-6, "{v}");
    }
}

#[test]
fn cornell_measurements_pack_to_plausible_tables() {
    let Some(src) = shared_asset("brdfs/cornell-pcg-spectral/cayman.brdf") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let pack = dir.path().join("cayman.ibrdf");
    let (values, nodes) = pack_cornell(&src, &pack, [12, 24, 12, 1], "f16");
    // The pack holds pbrt-v2's interpolant of the measurements at every node, to f16's
    // rounding: half an ulp, 2⁻¹¹ relative (2⁻²⁵ absolute below f16's normal range).
    let source = ibl_brdf::cornell::CornellBrdf::read(&src).unwrap();
    for ((wi, wo), v) in nodes.iter().zip(&values) {
        let exact = source.eval(*wi, *wo);
        let bound = exact.abs() * 2f32.powi(-11) + Rgb::splat(2f32.powi(-25));
        assert!(
            (*v - exact).abs().cmple(bound).all(),
            "node ({wi}, {wo}): packed {v}, measured interpolant {exact}"
        );
    }
    let info = ok(&["info", pack.to_str().unwrap()]);
    assert!(info.contains("source: Cornell"), "{info}");
    // A blue metallic paint: blue dominates, and it reflects less than it receives.
    let t = ibl_brdf::load_pack(&pack).unwrap();
    let b = ibl_brdf::Brdf::measured(std::sync::Arc::new(t));
    for theta in [0.0f32, 30.0, 60.0] {
        let wo = Vec3::new(theta.to_radians().sin(), 0.0, theta.to_radians().cos());
        let a = ibl_brdf::energy::directional_albedo(&b, wo, 4096);
        assert!(
            a.max_element() < 1.0 && a.min_element() > 0.0,
            "θo {theta}: {a}"
        );
        assert!(a.z > a.x, "θo {theta}: {a}");
    }
}

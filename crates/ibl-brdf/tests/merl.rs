//! MERL import: the nearest-bin lookup reproduces the reference reader's indexing (ported
//! independently here in f64), and "no data" entries never reach a render.

use ibl_brdf::merl;
use ibl_brdf::{Lookup, Table, Tabulated};
use ibl_core::{SampleStream, Vec3};
use std::f64::consts::PI;

/// BRDFRead.cpp's `std_coords_to_half_diff_coords` and index functions, in f64. Returns the
/// index and the distance (in bins) of the nearest bin boundary, to skip ties.
fn reference_index(wi: [f64; 3], wo: [f64; 3]) -> (usize, f64) {
    let norm = |v: [f64; 3]| {
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        [v[0] / l, v[1] / l, v[2] / l]
    };
    let h = norm([wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]]);
    let theta_h = h[2].acos();
    let phi_h = h[1].atan2(h[0]);
    // rotate_vector(v, axis, angle), Rodrigues.
    let rot = |v: [f64; 3], a: [f64; 3], ang: f64| {
        let (s, c) = ang.sin_cos();
        let d = a[0] * v[0] + a[1] * v[1] + a[2] * v[2];
        let cr = [
            a[1] * v[2] - a[2] * v[1],
            a[2] * v[0] - a[0] * v[2],
            a[0] * v[1] - a[1] * v[0],
        ];
        [0, 1, 2].map(|k| v[k] * c + a[k] * d * (1.0 - c) + cr[k] * s)
    };
    let t = rot(wi, [0.0, 0.0, 1.0], -phi_h);
    let d = rot(t, [0.0, 1.0, 0.0], -theta_h);
    let theta_d = d[2].acos();
    let mut phi_d = d[1].atan2(d[0]);
    let xh = (theta_h / (PI / 2.0) * 90.0 * 90.0).sqrt();
    let xd = theta_d / (PI / 2.0) * 90.0;
    if phi_d < 0.0 {
        phi_d += PI;
    }
    let xp = phi_d / PI * 180.0;
    let idx = |x: f64, n: usize| (x.max(0.0) as usize).min(n - 1);
    let margin = [xh, xd, xp]
        .iter()
        .map(|x| (x - x.round()).abs())
        .fold(f64::INFINITY, f64::min);
    (
        idx(xp, 180) + 180 * idx(xd, 90) + 16200 * idx(xh, 90),
        margin,
    )
}

#[test]
fn nearest_lookup_matches_the_reference_reader() {
    // Each entry holds its own index: a lookup returns which bin it hit.
    let mut raw = vec![0.0f64; 3 * merl::ENTRIES];
    for (i, v) in raw.iter_mut().take(merl::ENTRIES).enumerate() {
        *v = i as f64 / merl::SCALE[0];
    }
    let m = merl::parse(&encode(&raw)).unwrap();
    let t = Tabulated::new(Table::HalfDiff(m.table)).with_lookup(Lookup::Nearest);
    let mut checked = 0;
    for i in 0..20_000 {
        let mut s = SampleStream::from_seed(12, i);
        let a = ibl_core::warp::square_to_cosine_hemisphere(s.next_2d());
        let b = ibl_core::warp::square_to_cosine_hemisphere(s.next_2d());
        let (want, margin) = reference_index(
            a.to_array().map(|x| x as f64),
            b.to_array().map(|x| x as f64),
        );
        if margin < 1e-3 || a.z < 1e-3 || b.z < 1e-3 {
            continue;
        }
        let got = t.eval(a, b).x.round() as usize;
        assert_eq!(got, want, "ωi {a} ωo {b}");
        checked += 1;
    }
    assert!(checked > 19_000);
}

fn encode(raw: &[f64]) -> Vec<u8> {
    let mut b = Vec::with_capacity(12 + raw.len() * 8);
    for d in [90i32, 90, 180] {
        b.extend_from_slice(&d.to_le_bytes());
    }
    for v in raw {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

#[test]
fn no_data_entries_are_filled_and_counted() {
    // A smooth function, with every entry at θd ≥ 80 bins (grazing) marked missing in all
    // channels, plus a single hole in the green channel.
    let f = |ih: usize, id: usize, ip: usize| 200.0 + ih as f64 + 2.0 * id as f64 + 0.1 * ip as f64;
    let mut raw = vec![0.0f64; 3 * merl::ENTRIES];
    let mut missing = 0;
    for ih in 0..90 {
        for id in 0..90 {
            for ip in 0..180 {
                let i = ip + 180 * id + 16200 * ih;
                for c in 0..3 {
                    raw[c * merl::ENTRIES + i] = if id >= 80 { -1.0 } else { f(ih, id, ip) };
                }
                missing += (id >= 80) as u64;
            }
        }
    }
    let hole = 5 + 180 * 30 + 16200 * 10;
    raw[merl::ENTRIES + hole] = -1.0;
    let m = merl::parse(&encode(&raw)).unwrap();
    assert_eq!(m.no_data_entries, missing + 1);
    let v = m.table.values();
    assert!(v.iter().all(|x| x.min_element() >= 0.0 && x.is_finite()));
    // The single hole takes its neighbours' mean, which for a linear function is exact.
    let want = (f(10, 30, 5) * merl::SCALE[1]) as f32;
    assert!(
        (v[hole].y - want).abs() < 1e-4 * want,
        "{} vs {want}",
        v[hole].y
    );
    // Filled grazing entries continue from the last measured row.
    let last = (f(10, 79, 5) * merl::SCALE[0]) as f32;
    assert!((v[5 + 180 * 85 + 16200 * 10].x - last).abs() < 1e-4 * last);
    // A render-side lookup near the horizon sees no negative value.
    let t = Tabulated::new(Table::HalfDiff(m.table));
    let g = Vec3::new(0.999, 0.0, 0.04).normalize();
    assert!(
        t.eval(g, Vec3::new(-0.999, 0.03, 0.04).normalize())
            .min_element()
            >= 0.0
    );
    // All channels missing everywhere is an error.
    let all = vec![-1.0f64; 3 * merl::ENTRIES];
    let e = merl::parse(&encode(&all)).unwrap_err();
    assert!(format!("{e:#}").contains("no data at all"));
}

//! Tests of the system algorithms in `teleop_synth::lti`: every realization is checked through
//! its frequency response (never its matrices), computed here by a small local evaluator
//! `C (sI − A)⁻¹ B + D` with a complex LU.

// Test helpers outside `#[test]` functions (and the shared fixture loader) unwrap too: a failed
// unwrap in a test is a failed test with a location.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use nalgebra::DMatrix;
use num_complex::Complex64;
use proptest::prelude::*;
use teleop_synth::lti::connect::Connection;
use teleop_synth::lti::interconnect::{
    append, feedback, hstack, negate, parallel, scale_inputs, scale_outputs, series, vstack,
};
use teleop_synth::lti::lft::lft_lower;
use teleop_synth::lti::minreal::minreal;
use teleop_synth::lti::structure::{
    imaginary_axis_zeros, is_detectable, is_stabilizable, is_stable, poles,
};
use teleop_synth::lti::tf2ss::{tf2ss, tfm2ss};
use teleop_synth::{
    Continuous, DSs, NumericsError, Ss, StateSpace, TimeDomain, TransferFunction, TransferMatrix,
};

type CMat = DMatrix<Complex64>;

/// Agreement of frequency responses, relative to max(1, |G|).
const FREQ_TOL: f64 = 1e-9;

fn cplx(m: &DMatrix<f64>) -> CMat {
    m.map(|v| Complex64::new(v, 0.0))
}

/// `C (sI − A)⁻¹ B + D` at the complex point `s`.
fn eval_at<T: TimeDomain>(sys: &StateSpace<T>, s: Complex64) -> CMat {
    let n = sys.nstates();
    let d = cplx(sys.d());
    if n == 0 {
        return d;
    }
    let m = CMat::identity(n, n) * s - cplx(sys.a());
    let x = m.lu().solve(&cplx(sys.b())).expect("s is not a pole");
    cplx(sys.c()) * x + d
}

/// Frequency response at `w_rad_s` (continuous: s = jω; discrete: z = e^{jωTs}).
fn freq<T: TimeDomain>(sys: &StateSpace<T>, w_rad_s: f64) -> CMat {
    let s = match sys.domain().sample_time_s() {
        None => Complex64::new(0.0, w_rad_s),
        Some(ts) => Complex64::new(0.0, w_rad_s * ts).exp(),
    };
    eval_at(sys, s)
}

/// ‖x − y‖ / max(1, ‖y‖) (Frobenius).
fn rel_err(x: &CMat, y: &CMat) -> f64 {
    assert_eq!(x.shape(), y.shape(), "response shapes differ");
    (x - y).norm() / y.norm().max(1.0)
}

fn grid() -> Vec<f64> {
    (0..25)
        .map(|k| 10f64.powf(-2.0 + 5.0 * k as f64 / 24.0))
        .collect()
}

/// Assert that two systems have the same frequency response on the grid.
fn assert_same_response<T: TimeDomain>(x: &StateSpace<T>, y: &StateSpace<T>, what: &str) {
    for w in grid() {
        let e = rel_err(&freq(x, w), &freq(y, w));
        assert!(e < FREQ_TOL, "{what}: responses differ by {e:e} at ω = {w}");
    }
}

fn tf(num: &[f64], den: &[f64]) -> TransferFunction {
    TransferFunction::new(num, den).unwrap()
}

fn ss(a: &[&[f64]], b: &[&[f64]], c: &[&[f64]], d: &[&[f64]]) -> Ss {
    let mat = |rows: &[&[f64]], r: usize, c: usize| {
        if rows.is_empty() {
            DMatrix::zeros(r, c)
        } else {
            DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
        }
    };
    let dm = mat(d, 0, 0);
    let n = a.len();
    Ss::new(
        mat(a, n, n),
        mat(b, n, dm.ncols()),
        mat(c, dm.nrows(), n),
        dm,
    )
    .unwrap()
}

// ---------------------------------------------------------------- random systems

/// A random stable system: A = R − (n + ½)I with R uniform in [−1, 1], so by Gershgorin every
/// eigenvalue has Re λ ≤ −½ and no grid frequency is near a pole.
fn arb_ss(max_n: usize, p: usize, m: usize) -> impl Strategy<Value = Ss> {
    (0..=max_n).prop_flat_map(move |n| {
        let len = n * n + n * m + p * n + p * m;
        prop::collection::vec(-1.0f64..1.0, len).prop_map(move |v| {
            let mut it = v.into_iter();
            let mut take = |r: usize, c: usize| DMatrix::from_fn(r, c, |_, _| it.next().unwrap());
            let a = take(n, n) - DMatrix::identity(n, n) * (n as f64 + 0.5);
            let b = take(n, m);
            let c = take(p, n);
            let d = take(p, m);
            Ss::new(a, b, c, d).unwrap()
        })
    })
}

/// A random invertible, reasonably conditioned n×n matrix: I + 0.3·R.
fn arb_transform(n: usize) -> impl Strategy<Value = DMatrix<f64>> {
    prop::collection::vec(-1.0f64..1.0, n * n).prop_map(move |v| {
        DMatrix::identity(n, n) + DMatrix::from_vec(n, n, v) * (0.3 / n.max(1) as f64)
    })
}

// ---------------------------------------------------------------- tf2ss

#[test]
fn tf2ss_matches_transfer_function_values() {
    let cases = [
        tf(&[2.0], &[4.0]),
        tf(&[1.0], &[1.0, 1.0]),
        tf(&[3.0, 2.0], &[2.0, 3.0, 5.0]),
        tf(&[1.0, 0.0, 4.0], &[1.0, 2.0, 1.0]),
        tf(&[0.5, 1.0, 2.0, 3.0], &[2.0, 1.0, 4.0, 1.0]),
        tf(&[1.0], &[1.0, 0.0]),
        tf(&[0.0, 0.0, 7.0], &[0.0, 1.0, 0.5]),
    ];
    for g in &cases {
        let sys = tf2ss(g).unwrap();
        assert_eq!(sys.nstates(), g.den().len() - 1, "order of {g:?}");
        assert_eq!((sys.noutputs(), sys.ninputs()), (1, 1));
        for w in grid() {
            let want = g.eval(Complex64::new(0.0, w));
            let got = freq(&sys, w)[(0, 0)];
            let e = (got - want).norm() / want.norm().max(1.0);
            assert!(e < FREQ_TOL, "{g:?} at ω = {w}: {got} vs {want}");
        }
    }
}

#[test]
fn tfm2ss_matches_entries_and_minreal_removes_shared_poles() {
    let rows = vec![
        vec![
            tf(&[1.0], &[1.0, 1.0]),
            tf(&[2.0], &[1.0, 1.0]),
            tf(&[1.0, 3.0], &[1.0, 4.0, 2.0]),
        ],
        vec![
            tf(&[0.5], &[1.0]),
            tf(&[1.0, 0.0], &[1.0, 3.0]),
            tf(&[0.0], &[1.0]),
        ],
    ];
    let tfm = TransferMatrix::new(rows).unwrap();
    let sys = tfm2ss(&tfm).unwrap();
    assert_eq!((sys.noutputs(), sys.ninputs()), (2, 3));
    assert_eq!(sys.nstates(), 1 + 1 + 2 + 1);
    for w in grid() {
        let g = freq(&sys, w);
        for i in 0..2 {
            for j in 0..3 {
                let want = tfm.entry(i, j).unwrap().eval(Complex64::new(0.0, w));
                let e = (g[(i, j)] - want).norm() / want.norm().max(1.0);
                assert!(e < FREQ_TOL, "entry ({i},{j}) at ω = {w}");
            }
        }
    }
    // The two entries over (s+1) in row 0 share one mode: the minimal order is 4.
    let min = minreal(&sys, None).unwrap();
    assert_eq!(min.nstates(), 4);
    assert_same_response(&min, &sys, "minreal(tfm2ss)");
}

// ---------------------------------------------------------------- interconnect

fn mul(x: &CMat, y: &CMat) -> CMat {
    x * y
}

fn block_diag_c(x: &CMat, y: &CMat) -> CMat {
    let mut out = CMat::zeros(x.nrows() + y.nrows(), x.ncols() + y.ncols());
    out.view_mut((0, 0), x.shape()).copy_from(x);
    out.view_mut(x.shape(), y.shape()).copy_from(y);
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn interconnections_follow_transfer_algebra(
        g1 in arb_ss(3, 2, 3),
        g2 in arb_ss(3, 1, 2),
        g3 in arb_ss(3, 2, 3),
        g4 in arb_ss(3, 2, 2),
        k in arb_ss(3, 3, 2),
        s_in in prop::collection::vec(-2.0f64..2.0, 6),
    ) {
        let scale = DMatrix::from_vec(3, 2, s_in);
        let ser = series(&g1, &g2).unwrap();
        let par = parallel(&g1, &g3).unwrap();
        let app = append(&g1, &g2).unwrap();
        let hs = hstack(&g1, &g4).unwrap();
        let vs = vstack(&g1, &g3).unwrap();
        let neg = negate(&g1).unwrap();
        let si = scale_inputs(&g1, &scale).unwrap();
        let so = scale_outputs(&g1, &scale).unwrap();
        let fb_neg = feedback(&g1, &k, -1.0).unwrap();
        let fb_pos = feedback(&g1, &k, 1.0).unwrap();
        for w in [0.0, 0.05, 0.7, 3.0, 40.0] {
            let (f1, f2, f3, f4, fk) = (freq(&g1, w), freq(&g2, w), freq(&g3, w), freq(&g4, w), freq(&k, w));
            prop_assert!(rel_err(&freq(&ser, w), &mul(&f2, &f1)) < FREQ_TOL);
            prop_assert!(rel_err(&freq(&par, w), &(&f1 + &f3)) < FREQ_TOL);
            prop_assert!(rel_err(&freq(&app, w), &block_diag_c(&f1, &f2)) < FREQ_TOL);
            let mut hs_want = CMat::zeros(2, 5);
            hs_want.columns_mut(0, 3).copy_from(&f1);
            hs_want.columns_mut(3, 2).copy_from(&f4);
            prop_assert!(rel_err(&freq(&hs, w), &hs_want) < FREQ_TOL);
            let mut vs_want = CMat::zeros(4, 3);
            vs_want.rows_mut(0, 2).copy_from(&f1);
            vs_want.rows_mut(2, 2).copy_from(&f3);
            prop_assert!(rel_err(&freq(&vs, w), &vs_want) < FREQ_TOL);
            prop_assert!(rel_err(&freq(&neg, w), &(-&f1)) < FREQ_TOL);
            prop_assert!(rel_err(&freq(&si, w), &(&f1 * cplx(&scale))) < FREQ_TOL);
            prop_assert!(rel_err(&freq(&so, w), &(cplx(&scale) * &f1)) < FREQ_TOL);
            // y = G u', u' = r + sign·K y  ⇒  y = (I − sign·G K)⁻¹ G r.
            for (sys, sign) in [(&fb_neg, -1.0), (&fb_pos, 1.0)] {
                let loop_m = CMat::identity(2, 2) - &f1 * &fk * Complex64::new(sign, 0.0);
                let want = loop_m.lu().solve(&f1).unwrap();
                prop_assert!(rel_err(&freq(sys, w), &want) < 1e-8, "feedback sign {}", sign);
            }
        }
    }
}

#[test]
fn feedback_of_an_ill_posed_loop_is_singular() {
    let one = ss(&[], &[], &[], &[&[1.0]]);
    let g = tf2ss(&tf(&[1.0, 2.0], &[1.0, 3.0])).unwrap(); // D = 1
    assert!(matches!(
        feedback(&g, &one, 1.0),
        Err(NumericsError::Singular(_))
    ));
    // Negative feedback of the same loop is well posed: G/(1 + G).
    let fb = feedback(&g, &one, -1.0).unwrap();
    let want = tf2ss(&tf(&[1.0, 2.0], &[2.0, 5.0])).unwrap();
    assert_same_response(&fb, &want, "G/(1+G)");
}

#[test]
fn dimension_errors_name_the_mismatch() {
    let g12 = ss(&[&[-1.0]], &[&[1.0, 1.0]], &[&[1.0]], &[&[0.0, 0.0]]); // 1 output, 2 inputs
    let g11 = tf2ss(&tf(&[1.0], &[1.0, 1.0])).unwrap();
    if let Err(e) = series(&g12, &g11) {
        panic!("series (1×2)→(1×1) is valid: {e}");
    }
    match series(&g12, &g12) {
        Err(NumericsError::Dimension(msg)) => assert!(
            msg.contains("1 outputs") && msg.contains("2 inputs"),
            "{msg}"
        ),
        other => panic!("expected a dimension error, got {other:?}"),
    }
    assert!(matches!(
        parallel(&g11, &g12),
        Err(NumericsError::Dimension(_))
    ));
    assert!(matches!(
        vstack(&g11, &g12),
        Err(NumericsError::Dimension(_))
    ));
    assert!(matches!(
        hstack(&g11, &vstack(&g11, &g11).unwrap()),
        Err(NumericsError::Dimension(_))
    ));
    assert!(matches!(
        feedback(&g12, &g12, -1.0),
        Err(NumericsError::Dimension(_))
    ));
    assert!(matches!(
        scale_inputs(&g11, &DMatrix::zeros(2, 2)),
        Err(NumericsError::Dimension(_))
    ));
    assert!(matches!(
        scale_outputs(&g11, &DMatrix::zeros(2, 2)),
        Err(NumericsError::Dimension(_))
    ));
}

#[test]
fn discrete_systems_combine_only_with_equal_sample_times() {
    let mk = |ts: f64| {
        DSs::new_discrete(
            DMatrix::from_element(1, 1, 0.5),
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::from_element(1, 1, 1.0),
            DMatrix::from_element(1, 1, 0.0),
            ts,
        )
        .unwrap()
    };
    let (a, b) = (mk(0.01), mk(0.02));
    assert!(series(&a, &b).is_err());
    assert!(lft_lower(&append(&a, &a).unwrap(), &b, 1, 1).is_err());
    // z⁻¹-domain check of a series pair: (1/(z − 0.5))².
    let ser = series(&a, &a).unwrap();
    for w in [0.1, 10.0, 200.0] {
        let z = Complex64::new(0.0, w * 0.01).exp();
        let want = Complex64::new(1.0, 0.0) / ((z - 0.5) * (z - 0.5));
        let got = freq(&ser, w)[(0, 0)];
        assert!((got - want).norm() < FREQ_TOL * want.norm().max(1.0));
    }
}

// ---------------------------------------------------------------- lft

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn lft_lower_matches_its_formula(p in arb_ss(4, 3 + 2, 2 + 1), k in arb_ss(3, 1, 2)) {
        // P: w 2, u 1, z 3, y 2; K: 2 → 1, dynamic in most cases.
        let cl = lft_lower(&p, &k, 2, 1).unwrap();
        prop_assert_eq!((cl.noutputs(), cl.ninputs()), (3, 2));
        prop_assert_eq!(cl.nstates(), p.nstates() + k.nstates());
        for w in [0.0, 0.1, 1.3, 9.0, 70.0] {
            let fp = freq(&p, w);
            let fk = freq(&k, w);
            let p11 = fp.view((0, 0), (3, 2)).into_owned();
            let p12 = fp.view((0, 2), (3, 1)).into_owned();
            let p21 = fp.view((3, 0), (2, 2)).into_owned();
            let p22 = fp.view((3, 2), (2, 1)).into_owned();
            let loop_m = CMat::identity(2, 2) - &p22 * &fk;
            let want = &p11 + &p12 * &fk * loop_m.lu().solve(&p21).unwrap();
            let e = rel_err(&freq(&cl, w), &want);
            prop_assert!(e < 1e-8, "ω = {}: error {:e}", w, e);
        }
    }
}

#[test]
fn lft_errors() {
    // P = [[1, 1], [1, 1]] static with 1 w, 1 u, 1 z, 1 y; K = 1 ⇒ I − D22 DK = 0.
    let p = ss(
        &[&[-1.0]],
        &[&[1.0, 1.0]],
        &[&[1.0], &[1.0]],
        &[&[1.0, 1.0], &[1.0, 1.0]],
    );
    let one = ss(&[], &[], &[], &[&[1.0]]);
    assert!(matches!(
        lft_lower(&p, &one, 1, 1),
        Err(NumericsError::Singular(_))
    ));
    let k2 = ss(&[], &[], &[], &[&[0.5, 0.5]]);
    assert!(matches!(
        lft_lower(&p, &k2, 1, 1),
        Err(NumericsError::Dimension(_))
    ));
    assert!(matches!(
        lft_lower(&p, &one, 3, 1),
        Err(NumericsError::Dimension(_))
    ));
    // A well-posed static example: z = w + u, y = w + 0.5u, u = y ⇒ y = 2w, z = 3w.
    let p = ss(&[], &[], &[], &[&[1.0, 1.0], &[1.0, 0.5]]);
    let cl = lft_lower(&p, &one, 1, 1).unwrap();
    assert!((cl.d()[(0, 0)] - 3.0).abs() < 1e-14);
}

// ---------------------------------------------------------------- connect

fn interconnection_msg<T: std::fmt::Debug>(r: Result<T, NumericsError>) -> String {
    match r {
        Err(NumericsError::Interconnection(msg)) => msg,
        other => panic!("expected an interconnection error, got {other:?}"),
    }
}

#[test]
fn connect_feedback_loop_equals_feedback() {
    let g = tf2ss(&tf(&[1.0, 3.0], &[1.0, 2.0, 5.0])).unwrap();
    let k = tf2ss(&tf(&[2.0, 1.0], &[1.0, 4.0])).unwrap(); // biproper: an algebraic loop through D
    let mut net = Connection::new();
    net.block("G", &g, &["u"], &["y"]).unwrap();
    net.block("K", &k, &["y"], &["yk"]).unwrap();
    net.sum("u", &[("r", 1.0), ("yk", -1.0)]).unwrap();
    let sys = net.build(&["r"], &["y", "r"]).unwrap();
    let want = feedback(&g, &k, -1.0).unwrap();
    assert_same_response(
        &sys.select(&[0], &[0]).unwrap(),
        &want,
        "named feedback loop",
    );
    // An external output may name an external input: the second row is the identity.
    assert_same_response(
        &sys.select(&[1], &[0]).unwrap(),
        &ss(&[], &[], &[], &[&[1.0]]),
        "pass-through",
    );
}

#[test]
fn connect_series_chain_equals_series() {
    let g1 = tf2ss(&tf(&[1.0], &[1.0, 1.0])).unwrap();
    let g2 = tf2ss(&tf(&[1.0, 2.0], &[1.0, 3.0, 3.0])).unwrap();
    let g3 = tf2ss(&tf(&[3.0, 0.0], &[1.0, 5.0])).unwrap();
    let mut net = Connection::<Continuous>::new();
    // Registered out of order on purpose: order of declaration must not matter.
    net.block("G3", &g3, &["c"], &["d"]).unwrap();
    net.block("G1", &g1, &["a"], &["b"]).unwrap();
    net.block("G2", &g2, &["b"], &["c"]).unwrap();
    net.gain("z", 2.0, "d").unwrap();
    let sys = net.build(&["a"], &["d", "z"]).unwrap();
    let chain = series(&series(&g1, &g2).unwrap(), &g3).unwrap();
    assert_same_response(&sys.select(&[0], &[0]).unwrap(), &chain, "named chain");
    let twice = scale_outputs(&chain, &DMatrix::from_element(1, 1, 2.0)).unwrap();
    assert_same_response(&sys.select(&[1], &[0]).unwrap(), &twice, "gain on chain");
}

#[test]
fn connect_mimo_example_from_the_design_notes() {
    // x_m = P_m (f_h + f_ma), z1 = 2 x_m.
    let pm = tf2ss(&tf(&[1.0], &[0.7, 2.0, 50.0])).unwrap();
    let mut net = Connection::new();
    net.block("P_m", &pm, &["f_m_total"], &["x_m"]).unwrap();
    net.sum("f_m_total", &[("f_h", 1.0), ("f_ma", 1.0)])
        .unwrap();
    net.gain("z1", 2.0, "x_m").unwrap();
    let sys = net.build(&["f_h", "f_ma"], &["x_m", "z1"]).unwrap();
    assert_eq!((sys.noutputs(), sys.ninputs(), sys.nstates()), (2, 2, 2));
    for w in grid() {
        let p = freq(&pm, w)[(0, 0)];
        let want = CMat::from_row_slice(2, 2, &[p, p, p * 2.0, p * 2.0]);
        assert!(rel_err(&freq(&sys, w), &want) < FREQ_TOL, "ω = {w}");
    }
}

#[test]
fn connect_solves_a_well_posed_static_loop() {
    // e = r − y, y = 2e  ⇒  y = (2/3) r.
    let mut net = Connection::with_domain(Continuous);
    net.sum("e", &[("r", 1.0), ("y", -1.0)]).unwrap();
    net.gain("y", 2.0, "e").unwrap();
    let sys = net.build(&["r"], &["y"]).unwrap();
    assert_eq!(sys.nstates(), 0);
    assert!((sys.d()[(0, 0)] - 2.0 / 3.0).abs() < 1e-15);
}

#[test]
fn connect_reports_each_error_by_name() {
    let g = tf2ss(&tf(&[1.0], &[1.0, 1.0])).unwrap();

    // Undriven signal.
    let mut net = Connection::new();
    net.block("G", &g, &["q"], &["y"]).unwrap();
    let msg = interconnection_msg(net.build(&["r"], &["y"]));
    assert!(msg.contains("'q'") && msg.contains("not driven"), "{msg}");

    // Doubly driven: two blocks, a sum on a block output, an external input on a block output,
    // an external input listed twice.
    let mut net = Connection::new();
    net.block("G", &g, &["r"], &["y"]).unwrap();
    let msg = interconnection_msg(net.block("H", &g, &["r"], &["y"]));
    assert!(msg.contains("'y'") && msg.contains("driven twice"), "{msg}");
    let msg = interconnection_msg(net.sum("y", &[("r", 1.0)]));
    assert!(msg.contains("'y'") && msg.contains("driven twice"), "{msg}");
    let msg = interconnection_msg(net.build(&["r", "y"], &["y"]));
    assert!(
        msg.contains("'y'") && msg.contains("external input"),
        "{msg}"
    );
    let msg = interconnection_msg(net.build(&["r", "r"], &["y"]));
    assert!(msg.contains("'r'") && msg.contains("twice"), "{msg}");

    // Unknown output name.
    let msg = interconnection_msg(net.build(&["r"], &["nope"]));
    assert!(msg.contains("'nope'"), "{msg}");

    // Duplicate block name.
    let msg = interconnection_msg(net.block("G", &g, &["y"], &["y2"]));
    assert!(msg.contains("'G'") && msg.contains("duplicate"), "{msg}");

    // Wrong number of names.
    let msg = interconnection_msg(net.block("W", &g, &["r", "y"], &["w"]));
    assert!(msg.contains("'W'"), "{msg}");
    let msg = interconnection_msg(net.block("W", &g, &["r"], &[]));
    assert!(msg.contains("'W'"), "{msg}");

    // The failed registrations left the network intact: it still builds.
    let sys = net.build(&["r"], &["y"]).unwrap();
    assert_same_response(&sys, &g, "network after rejected edits");

    // An algebraic loop that is not well posed: e = r + y, y = e.
    let mut net = Connection::with_domain(Continuous);
    net.sum("e", &[("r", 1.0), ("y", 1.0)]).unwrap();
    net.gain("y", 1.0, "e").unwrap();
    let msg = interconnection_msg(net.build(&["r"], &["y"]));
    assert!(
        msg.contains("'e'") && msg.contains("'y'") && msg.contains("not well posed"),
        "{msg}"
    );

    // No block, no domain.
    let mut net = Connection::<Continuous>::new();
    net.gain("y", 1.0, "r").unwrap();
    let msg = interconnection_msg(net.build(&["r"], &["y"]));
    assert!(msg.contains("time domain"), "{msg}");
}

#[test]
fn connect_accepts_a_badly_scaled_but_well_posed_algebraic_loop() {
    // e = r + 1e-11·f, f = 1e8·e: loop gain 1e-3, so e = r / 0.999 exactly, but I − D·M =
    // [1 −1e-11; −1e8 1] has σ_min/σ_max ≈ 1e-16 unless the signals are rescaled — the shape
    // of a tiny H∞ controller feedthrough closed through a stiff spring. Well-posedness cannot
    // depend on units (N against µm), so this must build, and give the exact gain.
    let g = tf2ss(&tf(&[1.0], &[1.0, 2.0])).unwrap();
    let mut net = Connection::new();
    net.sum("e", &[("r", 1.0), ("f", 1e-11)]).unwrap();
    net.gain("f", 1e8, "e").unwrap();
    net.block("G", &g, &["e"], &["y"]).unwrap();
    let sys = net.build(&["r"], &["y", "e"]).unwrap();
    let want = scale_outputs(&g, &DMatrix::from_element(1, 1, 1.0 / 0.999)).unwrap();
    assert_same_response(&sys.select(&[0], &[0]).unwrap(), &want, "scaled loop");
    assert!((sys.d()[(1, 0)] - 1.0 / 0.999).abs() < 1e-12, "{}", sys.d());

    // The same loop at gain exactly 1 (1e-11 · 1e11) is not well posed in any units.
    let mut net = Connection::new();
    net.sum("e", &[("r", 1.0), ("f", 1e-11)]).unwrap();
    net.gain("f", 1e11, "e").unwrap();
    net.block("G", &g, &["e"], &["y"]).unwrap();
    let msg = interconnection_msg(net.build(&["r"], &["y"]));
    assert!(
        msg.contains("'e'") && msg.contains("'f'") && msg.contains("not well posed"),
        "{msg}"
    );
}

// ---------------------------------------------------------------- minreal

#[test]
fn minreal_cancels_a_pole_zero_pair() {
    let g1 = tf2ss(&tf(&[1.0, 1.0], &[1.0, 3.0])).unwrap();
    let g2 = tf2ss(&tf(&[1.0], &[1.0, 1.0])).unwrap();
    let ser = series(&g1, &g2).unwrap();
    assert_eq!(ser.nstates(), 2);
    let min = minreal(&ser, None).unwrap();
    assert_eq!(min.nstates(), 1);
    assert_same_response(&min, &tf2ss(&tf(&[1.0], &[1.0, 3.0])).unwrap(), "1/(s+3)");
    let p = poles(&min).unwrap();
    assert!((p[0] - Complex64::new(-3.0, 0.0)).norm() < 1e-12, "{p:?}");
}

/// `g` with `nu` uncontrollable and `no` unobservable states appended (coupled to the rest so that
/// the structure is not block diagonal), then mixed by the similarity `t`.
fn make_nonminimal(g: &Ss, extra: &[f64], nu: usize, no: usize, t: &DMatrix<f64>) -> Ss {
    let n = g.nstates();
    let (m, p) = (g.ninputs(), g.noutputs());
    let nt = n + nu + no;
    let mut e = extra.iter().copied().cycle();
    let mut next = || e.next().unwrap();
    // Order [x_o (unobservable, controllable), x (minimal), x_u (uncontrollable)]:
    // A = [[Ao, *, *], [0, A, *], [0, 0, Au]], B = [Bo; B; 0], C = [0, C, Cu].
    let mut a = DMatrix::zeros(nt, nt);
    let mut b = DMatrix::zeros(nt, m);
    let mut c = DMatrix::zeros(p, nt);
    for i in 0..nt {
        for j in i..nt {
            a[(i, j)] = next();
        }
        a[(i, i)] = -1.0 - next().abs();
    }
    a.view_mut((no, no), (n, n)).copy_from(g.a());
    for i in no..nt {
        for j in 0..no.min(i) {
            a[(i, j)] = 0.0;
        }
    }
    for i in no + n..nt {
        for j in no..no + n {
            a[(i, j)] = 0.0;
        }
    }
    for j in 0..m {
        for i in 0..no {
            b[(i, j)] = next();
        }
    }
    b.view_mut((no, 0), (n, m)).copy_from(g.b());
    c.view_mut((0, no), (p, n)).copy_from(g.c());
    for i in 0..p {
        for j in no + n..nt {
            c[(i, j)] = next();
        }
    }
    Ss::new(a, b, c, g.d().clone())
        .unwrap()
        .transform(t)
        .unwrap()
}

/// Rank tolerance for systems made non-minimal and then mixed by a non-orthogonal similarity.
const MIXED_TOL: f64 = 1e-10;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn minreal_reduces_to_the_minimal_order(
        g in arb_ss(4, 2, 2),
        extra in prop::collection::vec(-1.0f64..1.0, 64),
        nu in 0usize..3,
        no in 0usize..3,
        t in arb_transform(9),
    ) {
        let nt = g.nstates() + nu + no;
        let t = t.view((0, 0), (nt, nt)).into_owned();
        let big = make_nonminimal(&g, &extra, nu, no, &t);
        prop_assert_eq!(big.nstates(), nt);
        // The similarity leaves the removable parts coupled at the rounding level times the
        // conditioning of the staircase, which can exceed the default n²ε: name the tolerance,
        // as a user reducing a computed system would.
        let min = minreal(&big, Some(MIXED_TOL)).unwrap();
        // A random (A, B, C) is minimal, so the minimal order is g's.
        prop_assert_eq!(min.nstates(), g.nstates());
        for w in [0.0, 0.3, 2.0, 25.0] {
            prop_assert!(rel_err(&freq(&min, w), &freq(&g, w)) < 1e-8);
        }
        // The default tolerance never removes too much, and never changes the response.
        let min_default = minreal(&big, None).unwrap();
        prop_assert!(min_default.nstates() >= g.nstates());
        prop_assert!(min_default.nstates() <= nt);
        for w in [0.0, 0.3, 2.0, 25.0] {
            prop_assert!(rel_err(&freq(&min_default, w), &freq(&g, w)) < 1e-8);
        }
        // A minimal system keeps its order.
        prop_assert_eq!(minreal(&g, None).unwrap().nstates(), g.nstates());
    }
}

#[test]
fn minreal_removes_unused_blocks_of_a_connection() {
    let g = tf2ss(&tf(&[1.0], &[1.0, 1.0])).unwrap();
    let h = tf2ss(&tf(&[1.0], &[1.0, 2.0, 2.0])).unwrap();
    let mut net = Connection::new();
    net.block("G", &g, &["r"], &["y"]).unwrap();
    net.block("H", &h, &["y"], &["unused"]).unwrap();
    let sys = net.build(&["r"], &["y"]).unwrap();
    assert_eq!(sys.nstates(), 3);
    let min = minreal(&sys, None).unwrap();
    assert_eq!(min.nstates(), 1);
    assert_same_response(&min, &g, "G alone");
    // A system with no inputs has the transfer function D and no minimal states.
    let free = Ss::new(
        DMatrix::from_element(1, 1, -1.0),
        DMatrix::zeros(1, 0),
        DMatrix::from_element(1, 1, 1.0),
        DMatrix::zeros(1, 0),
    )
    .unwrap();
    assert_eq!(free.ninputs(), 0);
    assert_eq!(minreal(&free, None).unwrap().nstates(), 0);
    assert!(minreal(&g, Some(2.0)).is_err());
}

#[test]
fn minreal_keeps_the_paper_plants() {
    let mut seen = 0;
    for (name, fx) in common::fixtures("paper") {
        if fx.get("plant").is_none() {
            continue;
        }
        let plant = common::system(&fx["plant"]);
        let order = fx["plant_order_minimal"].as_u64().unwrap() as usize;
        assert_eq!(plant.nstates(), order, "{name}: fixture order");
        let min = minreal(&plant, None).unwrap();
        assert_eq!(min.nstates(), order, "{name}: minreal changed the order");
        assert_same_response(&min, &plant, &name);
        seen += 1;
    }
    assert_eq!(seen, 5, "expected the five κ plants");
}

// ---------------------------------------------------------------- structure

#[test]
fn poles_and_stability() {
    let g = tf2ss(&tf(&[1.0], &[1.0, 3.0, 2.0])).unwrap();
    let mut p: Vec<f64> = poles(&g).unwrap().iter().map(|z| z.re).collect();
    p.sort_by(f64::total_cmp);
    assert!(
        (p[0] + 2.0).abs() < 1e-12 && (p[1] + 1.0).abs() < 1e-12,
        "{p:?}"
    );
    assert!(is_stable(&g).unwrap());
    assert!(!is_stable(&tf2ss(&tf(&[1.0], &[1.0, -1.0])).unwrap()).unwrap());
    assert!(!is_stable(&tf2ss(&tf(&[1.0], &[1.0, 0.0, 4.0])).unwrap()).unwrap()); // ±2j
    assert!(is_stable(&ss(&[], &[], &[], &[&[3.0]])).unwrap());
    let dss = |a: f64| {
        DSs::new_discrete(
            DMatrix::from_row_slice(2, 2, &[a, 0.3, 0.0, 0.2]),
            DMatrix::zeros(2, 1),
            DMatrix::zeros(1, 2),
            DMatrix::zeros(1, 1),
            0.001,
        )
        .unwrap()
    };
    assert!(is_stable(&dss(0.9)).unwrap());
    assert!(!is_stable(&dss(-1.1)).unwrap());
    // A continuous-stable matrix is not a discrete-stable one.
    assert!(!is_stable(&dss(-1.5)).unwrap());
}

#[test]
fn stabilizability_and_detectability() {
    // Rotate the states so that the uncontrollable direction is not a coordinate axis.
    let (c, s) = (0.6f64, 0.8f64);
    let t = DMatrix::from_row_slice(3, 3, &[c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]);
    let rot = |a: DMatrix<f64>, b: DMatrix<f64>| {
        let tt = t.transpose();
        (&tt * a * &t, &tt * b)
    };
    let a = DMatrix::from_row_slice(3, 3, &[-1.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, -3.0]);
    // The unstable mode 2 is driven through state 2: stabilizable.
    let (ar, br) = rot(a.clone(), DMatrix::from_row_slice(3, 1, &[0.0, 1.0, 0.0]));
    assert!(is_stabilizable(&ar, &br, None).unwrap());
    // Only state 1 (mode −1) and 3 are driven; mode 2 is not reached: not stabilizable.
    let (ar, br) = rot(a.clone(), DMatrix::from_row_slice(3, 1, &[1.0, 0.0, 1.0]));
    assert!(!is_stabilizable(&ar, &br, None).unwrap());
    // Uncontrollable but stable modes are fine.
    let a_st = DMatrix::from_row_slice(3, 3, &[-1.0, 1.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0, -3.0]);
    let (ar, br) = rot(a_st, DMatrix::from_row_slice(3, 1, &[1.0, 0.0, 0.0]));
    assert!(is_stabilizable(&ar, &br, None).unwrap());
    // An uncontrollable integrator is not stabilizable.
    let a_int = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, 0.0]);
    assert!(!is_stabilizable(&a_int, &DMatrix::from_row_slice(2, 1, &[1.0, 0.0]), None).unwrap());

    // Detectability is the dual.
    let (ar, _) = rot(a.clone(), DMatrix::zeros(3, 1));
    let c_sees = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 0.0]) * &t; // sees mode 2 through x1
    assert!(is_detectable(&ar, &c_sees, None).unwrap());
    // Mode 2 (eigenvector (1, 3, 0)) is invisible to a C that reads only x3.
    let c_blind = DMatrix::from_row_slice(1, 3, &[0.0, 0.0, 1.0]) * &t;
    assert!(!is_detectable(&ar, &c_blind, None).unwrap());
    assert!(is_detectable(
        &a.transpose(),
        &DMatrix::from_row_slice(1, 3, &[0.0, 1.0, 0.0]),
        None
    )
    .unwrap());
    assert!(matches!(
        is_detectable(&a, &DMatrix::zeros(1, 2), None),
        Err(NumericsError::Dimension(_))
    ));
}

#[test]
fn imaginary_axis_zeros_are_found() {
    let parts = |g: &Ss| (g.a().clone(), g.b().clone(), g.c().clone(), g.d().clone());
    // (s² + 4)/(s + 1)²: zeros at ±2j.
    let notch = tf2ss(&tf(&[1.0, 0.0, 4.0], &[1.0, 2.0, 1.0])).unwrap();
    let (a, b, c, d) = parts(&notch);
    let z = imaginary_axis_zeros(&a, &b, &c, &d, None).unwrap();
    assert_eq!(z.len(), 1, "{z:?}");
    assert!((z[0] - 2.0).abs() < 1e-8, "{z:?}");
    // (s² + 2s + 4)/(s + 1)²: zeros at −1 ± √3 j, off the axis.
    let (a, b, c, d) = parts(&tf2ss(&tf(&[1.0, 2.0, 4.0], &[1.0, 2.0, 1.0])).unwrap());
    assert!(imaginary_axis_zeros(&a, &b, &c, &d, None)
        .unwrap()
        .is_empty());
    // (s² + 4)²(s² + 9)/(s + 1)⁶: a double zero pair at ±2j (a defective eigenvalue of A − BD⁻¹C,
    // computed only to about √ε) and a simple pair at ±3j.
    let num = [1.0, 0.0, 17.0, 0.0, 88.0, 0.0, 144.0];
    let den = [1.0, 6.0, 15.0, 20.0, 15.0, 6.0, 1.0];
    let (a, b, c, d) = parts(&tf2ss(&tf(&num, &den)).unwrap());
    let z = imaginary_axis_zeros(&a, &b, &c, &d, None).unwrap();
    assert!(
        z.len() == 2 && (z[0] - 2.0).abs() < 1e-6 && (z[1] - 3.0).abs() < 1e-8,
        "{z:?}"
    );
    // s/(s + 1) with D = 1: a zero at ω = 0.
    let (a, b, c, d) = parts(&tf2ss(&tf(&[1.0, 0.0], &[1.0, 1.0])).unwrap());
    let z = imaginary_axis_zeros(&a, &b, &c, &d, None).unwrap();
    assert!(z.len() == 1 && z[0].abs() < 1e-8, "{z:?}");

    // Tall, full column rank D (a D12-like case): [G; 0.5 G] keeps the zero, [G; 1/(s+3)] loses it.
    let half = scale_outputs(&notch, &DMatrix::from_element(1, 1, 0.5)).unwrap();
    let other = tf2ss(&tf(&[1.0], &[1.0, 3.0])).unwrap();
    let (a, b, c, d) = parts(&vstack(&notch, &half).unwrap());
    let z = imaginary_axis_zeros(&a, &b, &c, &d, None).unwrap();
    assert!(z.len() == 1 && (z[0] - 2.0).abs() < 1e-8, "{z:?}");
    let (a, b, c, d) = parts(&vstack(&notch, &other).unwrap());
    assert!(imaginary_axis_zeros(&a, &b, &c, &d, None)
        .unwrap()
        .is_empty());
    // Wide, full row rank D (a D21-like case), through the dual.
    let (a, b, c, d) = parts(&hstack(&notch, &half).unwrap());
    let z = imaginary_axis_zeros(&a, &b, &c, &d, None).unwrap();
    assert!(z.len() == 1 && (z[0] - 2.0).abs() < 1e-8, "{z:?}");
    let (a, b, c, d) = parts(&hstack(&notch, &other).unwrap());
    assert!(imaginary_axis_zeros(&a, &b, &c, &d, None)
        .unwrap()
        .is_empty());

    // D of neither full row nor column rank.
    let (a, b, c, d) = parts(&tf2ss(&tf(&[1.0], &[1.0, 1.0])).unwrap());
    assert!(matches!(
        imaginary_axis_zeros(&a, &b, &c, &d, None),
        Err(NumericsError::Assumption(_))
    ));
    let (a, b, c, d) = parts(&append(&notch, &other).unwrap());
    assert!(matches!(
        imaginary_axis_zeros(&a, &b, &c, &d, None),
        Err(NumericsError::Assumption(_))
    ));
}

#[test]
fn paper_plants_meet_the_hinf_rank_assumptions() {
    for (name, fx) in common::fixtures("paper") {
        if fx.get("plant").is_none() {
            continue;
        }
        let p = common::system(&fx["plant"]);
        let nw = fx["signals"]["w"].as_array().unwrap().len();
        let nu = fx["signals"]["u"].as_array().unwrap().len();
        let nz = fx["signals"]["z"].as_array().unwrap().len();
        let ny = fx["signals"]["y"].as_array().unwrap().len();
        assert_eq!((p.ninputs(), p.noutputs()), (nw + nu, nz + ny), "{name}");
        let a = p.a();
        let b1 = p.b().columns(0, nw).into_owned();
        let b2 = p.b().columns(nw, nu).into_owned();
        let c1 = p.c().rows(0, nz).into_owned();
        let c2 = p.c().rows(nz, ny).into_owned();
        let d12 = p.d().view((0, nw), (nz, nu)).into_owned();
        let d21 = p.d().view((nz, 0), (ny, nw)).into_owned();
        // SB10AD solved these plants, so (A4)/(A3) hold: no zeros on the axis.
        let z12 = imaginary_axis_zeros(a, &b2, &c1, &d12, None).unwrap();
        assert!(z12.is_empty(), "{name}: P12 axis zeros {z12:?}");
        let z21 = imaginary_axis_zeros(a, &b1, &c2, &d21, None).unwrap();
        assert!(z21.is_empty(), "{name}: P21 axis zeros {z21:?}");
        assert!(is_stabilizable(a, &b2, None).unwrap(), "{name}: (A, B2)");
        assert!(is_detectable(a, &c2, None).unwrap(), "{name}: (A, C2)");
    }
}

use super::*;
use crate::planning::problems::{RockSample, Tag, Tiger};

#[test]
fn tiger_tables_are_the_model_with_done_absorbing() {
    let t = tables(&Tiger::default(), Format::Pomdp, None).unwrap();
    assert_eq!((t.num_states, t.num_actions, t.num_obs), (3, 3, 3));
    assert_eq!(t.b0, vec![0.5, 0.5, 0.0]);
    // Listening keeps the tiger where it is; "done" (2) loops on itself with reward 0.
    assert_eq!(t.trans[0], vec![(0, 1.0)]);
    for a in 0..3 {
        assert_eq!(t.trans[2 * 3 + a], vec![(2, 1.0)]);
        assert_eq!(t.reward[2 * 3 + a], 0.0);
    }
    assert_eq!(t.reward[0], -1.0);
    // Hearing left behind the left door: 0.85.
    assert_eq!(t.obs[0], vec![(0, 0.85), (1, 1.0 - 0.85)]);
    for row in t.trans.iter().chain(t.obs.iter()) {
        let s: f64 = row.iter().map(|x| x.1).sum();
        assert!((s - 1.0).abs() < 1e-12);
    }
}

#[test]
fn file_size_is_the_written_length_in_both_formats() {
    let t = tables(&Tag::default(), Format::Pomdpx, None).unwrap();
    assert_eq!(t.num_states, 870);
    for f in [Format::Pomdp, Format::Pomdpx] {
        let mut out = Vec::new();
        write(&t, f, &mut out).unwrap();
        assert_eq!(out.len() as u64, file_size(&t, f));
    }
    let text = String::from_utf8(export(&Tiger::default(), Format::Pomdp, None).unwrap()).unwrap();
    assert!(text.contains("\nstates: 3\n") && text.contains("T: 0 : 0 : 0 1\n"));
    assert!(text.contains("O: 0 : 0 : 0 0.85\n") && text.contains("R: 1 : 0 : * : * -100\n"));
}

#[test]
fn the_size_guard_names_the_limit_and_the_estimate() {
    // RockSample(7, 8) has 12,545 states x 13 actions: far over 100 kB even at the
    // shortest line per entry, refused before its tables are built.
    let m = RockSample::new(7, 8).unwrap();
    let e = export(&m, Format::Pomdpx, Some(100_000)).unwrap_err();
    let CoreError::InvalidConfig { name, message } = e else {
        panic!("{e:?}")
    };
    assert_eq!(name, "max_bytes");
    assert!(message.contains("100.0 kB (100000 bytes)"), "{message}");
    assert!(message.contains("at least"), "{message}");
    // Just under the exact size: refused with the exact figure; at it: written.
    let size = file_size(
        &tables(&Tiger::default(), Format::Pomdp, None).unwrap(),
        Format::Pomdp,
    );
    let e = export(&Tiger::default(), Format::Pomdp, Some(size - 1)).unwrap_err();
    assert!(e.to_string().contains(&format!("({size} bytes)")), "{e}");
    assert!(!e.to_string().contains("at least"), "{e}");
    assert_eq!(
        export(&Tiger::default(), Format::Pomdp, Some(size))
            .unwrap()
            .len() as u64,
        size
    );
}

#[test]
fn numbers_read_back_exactly() {
    for x in [
        0.85,
        1.0 / 3.0,
        -100.0,
        1e-20,
        2.5e-7,
        123456.789,
        1e300,
        0.1 + 0.2,
    ] {
        let s = num(x);
        assert_eq!(s.parse::<f64>().unwrap(), x, "{s}");
        if s.contains('e') {
            assert!(s.split('e').next().unwrap().contains('.'), "{s}");
        }
    }
    assert_eq!(num(0.0), "0");
    assert_eq!(num(-1.0), "-1");
}

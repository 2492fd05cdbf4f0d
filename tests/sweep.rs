#[test]
fn shards_over_points_concatenate_to_the_whole_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let proto = prototype();
    let run = |out: &Path, shard: Option<&str>| {
        let mut args = vec![
            "sweep",
            s(&proto),
            "--plant",
            "rigid",
            "--runs",
            "2",
            "--set",
            SHORT,
            "--param",
            "controller.mmi.base.proximity=0.4:0.8:3",
            "--out",
            s(out),
            "--quiet",
            "--no-figures",
        ];
        if let Some(sh) = shard {
            args.extend(["--shard", sh]);
        }
        let o = mmi(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let whole = dir.path().join("whole");
    run(&whole, None);
    let parts = dir.path().join("parts");
    run(&parts, Some("0/2"));
    run(&parts, Some("1/2"));
    let (h, all) = read_csv(&whole.join("sweep.csv"));
    let (h0, mut rows) = read_csv(&parts.join("sweep-part-0-of-2.csv"));
    let (h1, r1) = read_csv(&parts.join("sweep-part-1-of-2.csv"));
    assert_eq!((&h0, &h1), (&h, &h));
    assert!(!rows.is_empty() && !r1.is_empty());
    rows.extend(r1);
    assert_eq!(rows, all);
}

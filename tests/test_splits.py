from perception import splits


def test_every_split_has_its_own_seed_and_the_test_split_is_big_enough():
    seeds = [splits.split_seed(splits.DEFAULT_SEED, s) for s in splits.STANDARD]
    assert len(set(seeds)) == len(seeds)
    by_name = {s.name: s for s in splits.STANDARD}
    assert set(by_name) == {"train", "val", "test"}
    assert by_name["test"].frames >= 1000


def test_the_command_renders_the_splits_it_is_asked_for(tmp_path, monkeypatch):
    calls = []
    from perception import generate

    # Rendering 4150 frames is what the command is for, not what a test can wait on.
    monkeypatch.setattr(generate, "main", lambda argv: calls.append(argv) or 0)
    assert splits.main(["--out", str(tmp_path), "--seed", "7", "--only", "val", "test"]) == 0
    got = {a[a.index("--split") + 1]: int(a[a.index("--seed") + 1]) for a in calls}
    assert got == {"val": 107, "test": 207}

from perception.data import splits


def test_every_split_has_its_own_seed_and_the_test_split_is_big_enough():
    seeds = [splits.split_seed(splits.DEFAULT_SEED, s) for s in splits.STANDARD]
    assert len(set(seeds)) == len(seeds)
    by_name = {s.name: s for s in splits.STANDARD}
    assert set(by_name) == {"train", "val", "test"}
    assert by_name["test"].frames >= 1000


def test_the_command_renders_the_splits_it_is_asked_for(tmp_path):
    cfgs = splits.split_configs(tmp_path, seed=7, only=("val", "test"))
    assert {c.split: c.seed for c in cfgs} == {"val": 107, "test": 207}
    assert {c.split: c.frames for c in cfgs} == {"val": 150, "test": 1000}
    assert all(c.out == tmp_path for c in cfgs)

import json

import numpy as np
import pytest

from perception.training.scaling import curve, fit, fit_at


def test_a_log_linear_curve_is_fitted_and_extrapolated():
    samples = np.array([1e3, 2e3, 4e3, 8e3, 16e3, 32e3])
    auc = 10 + 15 * np.log10(samples)
    trend = fit(samples, auc)
    assert trend.slope == pytest.approx(15) and trend.intercept == pytest.approx(10)
    assert trend.samples_for(10 + 15 * 6) == pytest.approx(1e6)
    assert trend.fitted_from == 8e3  # the later half
    assert fit(samples, -auc).samples_for(90) == float("inf")
    with pytest.raises(ValueError, match="two validations"):
        fit(samples[:1], auc[:1])


def test_a_run_in_rounds_is_fitted_at_its_schedules_ends_only():
    steps = np.array([1000, 2000, 3000, 4000, 5000, 6000])
    # a warm restart after step 3000: a dip, then a steep recovery that a fit over the later
    # half would take for the trend
    auc = np.array([50.0, 55.0, 60.0, 52.0, 58.0, 63.0])
    trend = fit_at(steps * 16.0, auc, [3000, 6000], batch=16)
    assert trend.slope == pytest.approx(3.0 / np.log10(2))
    assert trend.fitted_from == 3000 * 16
    assert fit(steps * 16.0, auc).slope > 3 * trend.slope
    with pytest.raises(ValueError, match="no validation at steps \\[4500\\]"):
        fit_at(steps * 16.0, auc, [3000, 4500], batch=16)
    with pytest.raises(ValueError, match="two validations"):
        fit_at(steps * 16.0, auc, [3000], batch=16)


def test_the_curve_is_read_from_a_run_log(tmp_path):
    (tmp_path / "run.json").write_text(json.dumps({"train": {"batch": 16}}))
    log = [
        {"kind": "train", "step": 10, "loss": 1.0},
        {"kind": "val", "step": 100, "add_s_auc": 20.0},
        {"kind": "val", "step": 200, "add_s_auc": 25.0},
        {"kind": "val", "step": 200, "add_s_auc": 26.0},  # logged again after a resume
    ]
    (tmp_path / "log.jsonl").write_text("\n".join(json.dumps(e) for e in log))
    s, a = curve(tmp_path)
    assert s.tolist() == [1600, 3200] and a.tolist() == [20.0, 26.0]


def test_the_curve_is_read_from_exported_weights():
    from pathlib import Path

    weights = Path(__file__).resolve().parents[1] / "perception" / "weights" / "wposenet.pt"
    s, a = curve(weights)
    assert len(s) >= 2 and s[0] > 0 and s[0] % 16 == 0 and np.all(np.diff(s) > 0)
    assert 0 < a.min() <= a.max() <= 100


@pytest.mark.slow
def test_a_checkpoint_validated_again_scores_what_its_training_logged(tiny_bop, tmp_path):
    # `--revalidate` puts a run's checkpoints on one validation set: on the set the run itself
    # validated on, it must give back the logged value (the same instances, points and seed).
    from perception.nn import checkpoint
    from perception.scaling import main
    from perception.train import config, parser
    from perception.training.pose_training import train
    from perception.training.scaling import revalidated_curve

    out = tmp_path / "run"
    args = ["--steps", "20", "--batch", "4", "--eval-every", "10", "--width", "0.25", "--quiet"]
    train(config(parser().parse_args(["--data", str(tiny_bop), "--out", str(out), *args])))
    last = out / "last.pt"
    ckpt = checkpoint.load(last, "wposenet")
    logged = [e for e in ckpt["history"] if e.get("kind") == "val" and e["step"] == 20]
    s, a = revalidated_curve([last], tiny_bop, "val")
    assert s.tolist() == [20 * 4]
    assert a[0] == pytest.approx(logged[0]["add_s_auc"], abs=1e-6)
    png = tmp_path / "scaling.png"
    again = ["--revalidate", "again", str(last), "--out", str(png)]
    assert main([str(last), *again, "--data", str(tiny_bop)]) == 0
    assert json.loads(png.with_suffix(".json").read_text())["runs"]["again"]["add_s_auc"] == [
        pytest.approx(a[0])
    ]
    with pytest.raises(SystemExit):
        main([str(last), *again])  # no --data to validate on

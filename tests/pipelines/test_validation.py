"""Early stopping: validation falls due every ``every`` steps and stops training once it stops improving."""

from urbanexp.pipelines.validation import EarlyStopping
from urbanexp.suites.jobs import ValidationSpec

CONFIG = ValidationSpec(every=100, episodes=2, patience=2, min_delta=0.05)


def test_training_stops_after_patience_validations_without_improvement():
    stopper = EarlyStopping(CONFIG)
    assert not stopper.due(99) and stopper.due(100)
    assert not stopper.record({"a": 0.2, "b": 0.4}, 100)  # first: the best so far
    assert not stopper.due(150) and stopper.due(200)
    assert not stopper.record({"a": 0.5, "b": 0.5}, 200)  # improved by 0.2
    assert stopper.metrics["validation/best_success_rate"] == 0.5
    assert not stopper.record({"a": 0.52, "b": 0.5}, 300)  # +0.01: not an improvement
    resumed = EarlyStopping(CONFIG)
    resumed.load_state(stopper.state())  # a resumed job goes on counting
    assert resumed.record({"a": 0.5, "b": 0.5}, 400)
    assert "has not improved by 0.05 for 2 validations" in resumed.note


def test_without_a_validation_block_nothing_is_due():
    assert not EarlyStopping(None).due(10**9)

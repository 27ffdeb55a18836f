"""``emg_control`` config bounds and bad EMG input: one-line errors naming the field or file,
checked without running the experiment."""

from __future__ import annotations

import math
import re
from pathlib import Path

import annotated_types
import numpy as np
import pytest
from pydantic import BaseModel

from experiments.core.config import ConfigError, ExperimentConfig, read_yaml, validate
from experiments.fields.weights import Weights
from experiments.kinds.emg_control.run import Config
from ocp.emg.processing import (
    EMGError,
    EMGNaNError,
    EMGRecording,
    ProcessingConfig,
    process,
    read_emg_csv,
    write_emg_csv,
)
from ocp.emg.synthetic import SubjectConfig, channel_map
from ocp.movements import library_movements, movement_keys

BUNDLED = Path(__file__).resolve().parents[1] / "experiments" / "emg_control.yaml"


def _config(**changes) -> Config:
    """The bundled config with dotted-path changes, validated as the CLI does."""
    data = read_yaml(BUNDLED)
    for path, value in changes.items():
        node = data
        *parents, last = path.split("__")
        for key in parents:
            node[key] = dict(node.get(key) or {})
            node = node[key]
        node[last] = value
    return validate(Config, data, str(BUNDLED))


def _numeric_fields(model: type[BaseModel], prefix: str = ""):
    """(dotted name, FieldInfo) of every int/float field below ``model``, less the fields
    every experiment kind shares (``ExperimentConfig``, ``Weights``)."""
    shared = set(ExperimentConfig.model_fields) if model is Config else set()
    for name, field in model.model_fields.items():
        annotation = field.annotation
        if name in shared or annotation is Weights:
            continue
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            yield from _numeric_fields(annotation, f"{prefix}{name}.")
        elif annotation in (int, float, float | None):
            yield f"{prefix}{name}", field


NUMERIC = dict(_numeric_fields(Config))


def _upper(field) -> float | None:
    for item in field.metadata:
        if isinstance(item, annotated_types.Le):
            return item.le
        if isinstance(item, annotated_types.Lt):
            return item.lt
    return None


def test_the_bundled_config_is_within_every_bound():
    config = _config()
    assert config.subject.rest_s == 0.5 and config.trace_key() == "grasp/neutral"
    assert len(NUMERIC) >= 25  # subject, processing, regression, selection, timing, stiffness


@pytest.mark.parametrize("name", sorted(NUMERIC))
def test_every_numeric_field_has_a_stated_upper_bound_that_is_enforced(name):
    field = NUMERIC[name]
    upper = _upper(field)
    assert upper is not None, f"{name} has no upper bound"
    numbers = re.findall(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?", field.description)
    assert float(upper) in {float(x) for x in numbers}, (
        f"{name}: the bound {upper} is not stated in {field.description!r}"
    )
    too_big = upper * 10 + 1 if upper > 0 else upper + 1
    with pytest.raises(ConfigError, match=rf"field '{re.escape(name)}'"):
        _config(**{name.replace(".", "__"): too_big})
    with pytest.raises(ConfigError, match=rf"field '{re.escape(name)}'"):
        _config(**{name.replace(".", "__"): math.inf})


def test_the_reported_crashes_are_config_errors_naming_the_field():
    with pytest.raises(ConfigError, match=r"field 'subject.rest_s': .*less than or equal to 10"):
        _config(subject__rest_s=1e9)  # was a MemoryError
    with pytest.raises(ConfigError, match=r"field 'subject.rate_hz': .*less than or equal to 2"):
        _config(subject__rate_hz=math.inf)  # was an OverflowError
    with pytest.raises(ConfigError, match=r"field 'subject.delay_s'"):
        _config(subject__delay_s=math.nan)
    with pytest.raises(ConfigError, match=r"field 'subject': dropout_s: 0.8 s; allowed: shorter"):
        _config(subject__dropout_s=0.8, subject__rest_s=0.5, subject__ramp_s=0.2)


def test_movements_are_checked_against_the_library():
    with pytest.raises(ConfigError, match=r"field 'movements': unknown movement 'juggle'"):
        _config(movements=["juggle"])  # used to blame trace_movement
    with pytest.raises(ConfigError, match=r"field 'movements': 'grasp/sideways' .* variant"):
        _config(movements=["grasp/sideways"])
    with pytest.raises(ConfigError, match=r"field 'sweep.movements': unknown movement 'jump'"):
        _config(sweep__movements=["jump"])
    with pytest.raises(ConfigError, match=r"field 'trace_movement': unknown movement"):
        _config(trace_movement="wave")
    with pytest.raises(
        ConfigError, match=r"field 'trace_movement': 'wrist_fe' is not in movements"
    ):
        _config(movements=["grasp"], trace_movement="wrist_fe")
    with pytest.raises(
        ConfigError, match=r"field 'selection.drop_movements': \['fist_fe/neutral'\]"
    ):
        _config(
            movements=["grasp", "wrist_fe"],
            trace_movement="grasp",
            selection__drop_movements=["fist_fe/neutral"],
        )
    assert _config(movements=["grasp"], trace_movement="grasp").trace_key() == "grasp/neutral"


def test_movement_keys_round_trip_the_library():
    keys = library_movements()
    assert movement_keys(["all"]) == keys and len(keys) == 17
    assert movement_keys(keys) == keys  # every library key is accepted as it is
    assert movement_keys(["grasp", "wrist_fe/pronated"]) == ["grasp/neutral", "wrist_fe/pronated"]
    with pytest.raises(ValueError, match=r"^entries: unknown movement 'all'"):
        movement_keys(["all", "grasp"], "entries")  # 'all' only alone


def test_sweep_levels_obey_the_subject_bounds():
    with pytest.raises(ConfigError, match=r"field 'sweep.levels': crosstalk: 2.0: .*less than"):
        _config(sweep__levels={"crosstalk": [0.1, 2.0]})
    with pytest.raises(ConfigError, match=r"field 'sweep.levels': delay_s: -0.1: .*greater"):
        _config(sweep__levels={"delay_s": [-0.1]})
    assert _config(sweep__levels={"motor_noise": [0.0, 10.0]}).sweep.points() == [
        ("motor_noise", 0.0),
        ("motor_noise", 10.0),
    ]


def _recording(value: float) -> EMGRecording:
    mapping = channel_map()
    time = np.arange(2000) / 2000.0
    data = np.random.default_rng(0).standard_normal((time.size, len(mapping.channels)))
    data[700, 3] = value
    return EMGRecording(time, data, mapping.channels, "unit-test recording")


def test_infinite_emg_samples_are_a_one_line_error_naming_file_and_channel(tmp_path):
    bad = _recording(np.inf)
    path = tmp_path / "grasp__neutral__rep01.csv"
    write_emg_csv(path, bad)
    with pytest.raises(EMGError, match=r"grasp__neutral__rep01.csv: channel FDS_1: 1 infinite"):
        read_emg_csv(path, channel_map())
    with pytest.raises(EMGError, match=r"^unit-test recording: channel FDS_1: .* sample 700\);"):
        process(_recording(-np.inf))
    message = ""
    try:
        process(bad)
    except EMGError as exc:
        message = str(exc)
    assert "\n" not in message and "allowed" in message
    # NaN stays a drop-out, handled by nan_policy, and finite input passes
    with pytest.raises(EMGNaNError, match="FDS_1"):
        process(_recording(np.nan), ProcessingConfig(nan_policy="reject"))
    filled = process(_recording(np.nan), ProcessingConfig(nan_policy="interpolate"))
    assert filled.nan_segments[0].channel == "FDS_1" and np.all(np.isfinite(filled.data))


def test_test_repetitions_are_bounded():
    with pytest.raises(ConfigError, match=r"field 'test_repetitions.0': .*greater than 0"):
        _config(test_repetitions=[0])
    with pytest.raises(ConfigError, match=r"field 'processing.threshold.value': .*0 to 1000"):
        _config(processing__threshold={"mode": "value", "value": [0.1, -1.0]})
    with pytest.raises(ConfigError, match=r"field 'processing.threshold.quiet_segment_s'"):
        _config(processing__threshold={"quiet_segment_s": [0.0, float("inf")]})
    with pytest.raises(
        ConfigError, match=r"field 'test_repetitions': \[11\] exceed subject.repetitions"
    ):
        _config(test_repetitions=[11])


def test_subject_config_alone_enforces_its_bounds():
    with pytest.raises(ValueError, match="rest_s"):
        SubjectConfig(rest_s=1e9)
    with pytest.raises(ValueError, match="rate_hz"):
        SubjectConfig(rate_hz=math.inf)


def test_a_badly_named_recording_is_named_by_its_whole_path(tmp_path):
    """Issue 26 item 14: the message named only the file's basename."""
    from ocp.emg.processing import read_recording_set, write_channel_map

    write_channel_map(tmp_path / "mapping.csv", channel_map())
    write_emg_csv(tmp_path / "grasp__neutral__repXX.csv", _recording(0.0))
    with pytest.raises(EMGError) as caught:
        read_recording_set(tmp_path, ["grasp/neutral"])
    assert str(caught.value) == (
        f"recordings: {tmp_path / 'grasp__neutral__repXX.csv'}: expected grasp__neutral__repNN.csv"
    )

"""EMG: the seed's processing chain, a synthetic subject made from CMEs, decoding evaluated.

Processing (seed chapter 3, EMG part): demean, full-wave rectify, threshold, low-pass,
resample to the frames; NaN segments are filled or the recording rejected. The synthetic
subject turns CMEs into EMG channels through a source and crosstalk mixing with noise.

``processing``: recordings, the processing chain, CSV files
    ``EMGError``, ``EMGNaNError``, ``NaNSegment``, ``ChannelMap``, ``EMGRecording``,
    ``ThresholdConfig``, ``ProcessingConfig``, ``sampling_rate``, ``demean``,
    ``rectify``, ``estimate_threshold``, ``check_finite``, ``apply_threshold``,
    ``check_filter_rate``,
    ``lowpass``, ``resample``, ``nan_segments``, ``fill_nan``, ``process``,
    ``at_times``, ``read_channel_map``, ``read_emg_csv``, ``write_emg_csv``,
    ``recording_file``, ``write_recording_set``, ``read_recording_set``

``synthetic``: a SYNTHETIC subject made from CMEs
    ``SubjectConfig``, ``VirtualSubject``, ``channel_map``, ``crosstalk_matrix``,
    ``source_matrix``

``decoding``: decoding evaluated (movement cases, datasets, tracking and reconstruction
scores, the seed's selection)
    ``MovementCase``, ``Dataset``, ``Decoder``, ``synthetic_recordings``,
    ``make_dataset``, ``split_pairs``, ``dof_kinds``, ``dof_deviation``, ``error_pct_peak``,
    ``evaluate``, ``cme_tracking``, ``deviation_medians``, ``select_worst``

``loop_timing``: ms per control frame and the accuracy cost of faster forward steps
    ``time_control_loop``, ``step_accuracy``, ``timed_calls``
"""

from ocp.emg.decoding import (
    Dataset,
    Decoder,
    MovementCase,
    cme_tracking,
    deviation_medians,
    dof_deviation,
    dof_kinds,
    error_pct_peak,
    evaluate,
    make_dataset,
    select_worst,
    split_pairs,
    synthetic_recordings,
)
from ocp.emg.loop_timing import step_accuracy, time_control_loop, timed_calls
from ocp.emg.processing import (
    ChannelMap,
    EMGError,
    EMGNaNError,
    EMGRecording,
    NaNSegment,
    ProcessingConfig,
    ThresholdConfig,
    apply_threshold,
    at_times,
    check_filter_rate,
    check_finite,
    demean,
    estimate_threshold,
    fill_nan,
    lowpass,
    nan_segments,
    process,
    read_channel_map,
    read_emg_csv,
    read_recording_set,
    recording_file,
    rectify,
    resample,
    sampling_rate,
    write_emg_csv,
    write_recording_set,
)
from ocp.emg.synthetic import (
    SubjectConfig,
    VirtualSubject,
    channel_map,
    crosstalk_matrix,
    source_matrix,
)

__all__ = [
    "ChannelMap",
    "Dataset",
    "Decoder",
    "EMGError",
    "EMGNaNError",
    "EMGRecording",
    "MovementCase",
    "NaNSegment",
    "ProcessingConfig",
    "SubjectConfig",
    "ThresholdConfig",
    "VirtualSubject",
    "apply_threshold",
    "at_times",
    "channel_map",
    "check_filter_rate",
    "check_finite",
    "cme_tracking",
    "crosstalk_matrix",
    "demean",
    "deviation_medians",
    "dof_deviation",
    "dof_kinds",
    "error_pct_peak",
    "estimate_threshold",
    "evaluate",
    "fill_nan",
    "lowpass",
    "make_dataset",
    "nan_segments",
    "process",
    "read_channel_map",
    "read_emg_csv",
    "read_recording_set",
    "recording_file",
    "rectify",
    "resample",
    "sampling_rate",
    "select_worst",
    "source_matrix",
    "split_pairs",
    "step_accuracy",
    "synthetic_recordings",
    "time_control_loop",
    "timed_calls",
    "write_emg_csv",
    "write_recording_set",
]

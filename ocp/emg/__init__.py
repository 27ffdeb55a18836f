"""EMG: the seed's processing chain and a synthetic subject made from CMEs.

Processing (seed chapter 3, EMG part): demean, full-wave rectify, threshold, low-pass,
resample to the frames; NaN segments are filled or the recording rejected. The synthetic
subject turns CMEs into EMG channels through a source and crosstalk mixing with noise.

``processing``: recordings, the processing chain, CSV files
    ``EMGError``, ``EMGNaNError``, ``NaNSegment``, ``ChannelMap``, ``EMGRecording``,
    ``ThresholdConfig``, ``ProcessingConfig``, ``sampling_rate``, ``demean``,
    ``rectify``, ``estimate_threshold``, ``apply_threshold``, ``check_filter_rate``,
    ``lowpass``, ``resample``, ``nan_segments``, ``fill_nan``, ``process``,
    ``at_times``, ``read_channel_map``, ``read_emg_csv``, ``write_emg_csv``,
    ``recording_file``, ``write_recording_set``, ``read_recording_set``

``synthetic``: a SYNTHETIC subject made from CMEs
    ``SubjectConfig``, ``VirtualSubject``, ``channel_map``, ``crosstalk_matrix``,
    ``source_matrix``
"""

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
    "EMGError",
    "EMGNaNError",
    "EMGRecording",
    "NaNSegment",
    "ProcessingConfig",
    "SubjectConfig",
    "ThresholdConfig",
    "VirtualSubject",
    "apply_threshold",
    "at_times",
    "channel_map",
    "check_filter_rate",
    "crosstalk_matrix",
    "demean",
    "estimate_threshold",
    "fill_nan",
    "lowpass",
    "nan_segments",
    "process",
    "read_channel_map",
    "read_emg_csv",
    "read_recording_set",
    "recording_file",
    "rectify",
    "resample",
    "sampling_rate",
    "source_matrix",
    "write_emg_csv",
    "write_recording_set",
]

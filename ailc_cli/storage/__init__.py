"""HDF5 results files: layout, writer, reader (h5py lives only here); the results-sink contract (sink.py)."""

from .results import SCHEMA_VERSION, ResultsWriter, RunData, StepCheck, load_results, open_results
from .sink import ResultsSink

__all__ = ["SCHEMA_VERSION", "ResultsSink", "ResultsWriter", "RunData", "StepCheck", "load_results", "open_results"]

"""HDF5 results files: layout, writer, reader (h5py lives only here)."""

from .results import SCHEMA_VERSION, ResultsWriter, RunData, StepCheck, load_results, open_results

__all__ = ["SCHEMA_VERSION", "ResultsWriter", "RunData", "StepCheck", "load_results", "open_results"]

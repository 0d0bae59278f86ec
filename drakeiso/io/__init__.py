"""File input/output: AT2 ground motions, measured datasets, atomic writes."""
from drakeiso.io.at2 import G, GroundMotionRecord, read_at2, write_at2
from drakeiso.io.atomic import (atomic_path, atomic_write_bytes, atomic_write_json,
                                atomic_write_text)
from drakeiso.io.dataset import (Dataset, DatasetManifest, TestData, TestSpec,
                                 check_uniform_sampling, load_dataset, write_dataset)

__all__ = [
    "G", "GroundMotionRecord", "read_at2", "write_at2",
    "atomic_path", "atomic_write_bytes", "atomic_write_json", "atomic_write_text",
    "Dataset", "DatasetManifest", "TestData", "TestSpec", "check_uniform_sampling",
    "load_dataset", "write_dataset",
]

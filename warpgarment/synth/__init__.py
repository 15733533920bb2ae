"""The data factory: seeded garments draped, carried onto sampled bodies and through motions by
the simulator, rendered into the samples the priors train on and the fitter reads."""

from .corrupt import corrupt_normals
from .factory import SynthConfig, check_drape, garment_task
from .ranges import (MOTION_CHOICES, PHENOTYPE_RANGES, PITCH_RANGE, POSE_JITTER, YAW_RANGE,
                     split_of)
from .run import read_manifest, read_runs, synthesize
from .sample import SAMPLE_KEYS, read_sample

__all__ = ["MOTION_CHOICES", "PHENOTYPE_RANGES", "PITCH_RANGE", "POSE_JITTER", "SAMPLE_KEYS",
           "YAW_RANGE", "SynthConfig", "check_drape", "corrupt_normals", "garment_task",
           "read_manifest", "read_runs", "read_sample", "split_of", "synthesize"]

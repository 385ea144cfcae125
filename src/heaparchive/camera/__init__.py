"""A camera's calibration from a run's first frames: the floor, the wall and the roll found in
the empty cell, written into the metadata (`heaparchive calibrate`) and used by the pipeline's
calibration stage (`pipeline/stages.py`). Built on `measure/`'s pure kernels; reads the video.
"""

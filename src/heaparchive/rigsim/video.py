"""Writing the files: the video (H.264 in .mp4, MJPEG in .avi or lossless FFV1 in .mkv) and the small text files.

Bit-identical output for a seed: x264 runs with its assembly off and one thread (its decisions otherwise follow
the CPU's SIMD and the thread count), and the muxers run bitexact (no version strings, no random ids).
Grey levels go to H.264/MJPEG as the luma plane with neutral chroma: limited range (16..235) for H.264, as a
decoder expects it, full range for MJPEG; FFV1 stores the grey plane itself.
"""
from __future__ import annotations

import csv
import json

import av
import numpy as np

EXT = {"h264": ".mp4", "mjpeg": ".avi", "ffv1": ".mkv"}


class VideoWriter:
    def __init__(self, path, width, height, fps, *, codec="h264", crf=23, preset="ultrafast"):
        self.codec, self.w, self.h = codec, width, height
        self.out = av.open(path, "w", options={"fflags": "+bitexact"})
        if codec == "h264":
            s = self.out.add_stream("libx264", rate=fps)
            s.pix_fmt = "yuv420p"
            s.options = {"crf": str(crf), "preset": preset,
                         "x264-params": "asm=0:threads=1:sliced-threads=0:lookahead-threads=1"}
        elif codec == "mjpeg":
            s = self.out.add_stream("mjpeg", rate=fps)
            s.pix_fmt = "yuvj420p"
            s.options = {"q:v": str(max(2, min(31, int(crf) // 6)))}
        elif codec == "ffv1":
            s = self.out.add_stream("ffv1", rate=fps)
            s.pix_fmt = "gray"
            s.options = {"threads": "1"}
        else:
            raise ValueError(f"codec {codec!r}")
        s.width, s.height = width, height
        s.codec_context.thread_count = 1
        try:
            s.codec_context.flags |= "BITEXACT"  # PyAV's flag enum accepts names
        except Exception:
            pass
        self.s = s
        self.i = 0
        self._chroma = np.full((height // 2, width), 128, np.uint8)

    def write(self, gray):
        if self.codec == "ffv1":
            f = av.VideoFrame.from_ndarray(gray, format="gray")
        else:
            y = gray if self.codec == "mjpeg" else (16 + (gray.astype(np.uint16) * 219 + 127) // 255).astype(np.uint8)
            f = av.VideoFrame.from_ndarray(np.vstack([y, self._chroma]), format=self.s.pix_fmt)
        f.pts = self.i
        self.i += 1
        for pk in self.s.encode(f):
            self.out.mux(pk)

    def close(self):
        for pk in self.s.encode():
            self.out.mux(pk)
        self.out.close()


def write_json(path, obj):
    with open(path, "w") as f:
        json.dump(obj, f, indent=1)
        f.write("\n")


def write_rig_log(path, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["t_s", "event", "container_cm"])
        for t, ev, c in rows:
            w.writerow([f"{t:.4f}".rstrip("0").rstrip(".") if t else "0.0", ev, f"{c:.4f}"])

"""Frame sources: a camera index, a video file or a folder of images, read on a thread.

Reading happens on a daemon thread so that a camera whose driver blocks forever cannot hang the
control loop: ``read(timeout)`` waits at most ``timeout`` seconds and raises ``CameraFault``.

- camera index (``--camera 0``): *live*. The thread grabs continuously and keeps only the newest
  frame; ``read(newer_than=t)`` returns a frame captured after ``t`` (after the last motion), so
  the policy never acts on a picture taken before the robot moved.
- video file / image folder: *replay*. Frames are delivered in order, one per ``read``; the end of
  the file is "the camera stopped delivering" (a fault: the episode had not ended).

Frames are returned as uint8 (H, W, 3) **RGB** (OpenCV decodes BGR; converted here once).
``open_camera`` turns a ``--camera`` value into a source: these, or the ``ros2`` / ``dds`` adapters'
cameras (imported only when asked for).
"""

from __future__ import annotations

import queue
import sys
import threading
import time
from pathlib import Path
from typing import Optional

import numpy as np

from gmn_edge.faults import CameraFault

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".ppm", ".tif", ".tiff", ".webp")
_END = object()


class FrameSource:
    """``FrameSource(spec)``; ``open()``, ``read(timeout, newer_than)``, ``close()``."""

    def __init__(self, spec: str) -> None:
        self.spec = str(spec)
        path = Path(self.spec)
        if self.spec.isdigit():
            self.kind, self.live = "camera", True
        elif path.is_dir():
            self.kind, self.live = "folder", False
            self.files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            if not self.files:
                raise ValueError(f"--camera {self.spec}: the folder has no images ({', '.join(IMAGE_SUFFIXES)})")
        elif path.is_file():
            self.kind, self.live = "video", False
        else:
            raise ValueError(f"--camera {self.spec!r}: expected a camera index, a video file or an image folder")
        self._queue: queue.Queue = queue.Queue(maxsize=1 if self.live else 4)
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._latest: Optional[tuple[float, np.ndarray]] = None
        self._lock = threading.Condition()
        self._error: Optional[str] = None
        self.frames_delivered = 0
        self._warned_alpha = False

    # -- producer side (thread) ------------------------------------------------------------------
    def _frames(self):
        import cv2

        if self.kind == "folder":
            for f in self.files:
                # As stored: a grayscale or 16-bit file is not silently made colour / 8-bit (the model
                # refuses it, naming the shape); an alpha channel is dropped (_to_rgb).
                img = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
                if img is None:
                    raise IOError(f"cannot decode image {f}")
                yield img
            return
        cap = cv2.VideoCapture(int(self.spec) if self.kind == "camera" else self.spec)
        if not cap.isOpened():
            raise IOError(f"cannot open {self.kind} {self.spec}")
        try:
            while not self._stop.is_set():
                ok, img = cap.read()
                if not ok:
                    return
                yield img
        finally:
            cap.release()

    def _run(self) -> None:
        import cv2

        try:
            for bgr in self._frames():
                if self._stop.is_set():
                    return
                rgb = self._to_rgb(bgr)
                if self.live:
                    with self._lock:
                        self._latest = (time.monotonic(), rgb)
                        self._lock.notify_all()
                else:
                    while not self._stop.is_set():
                        try:
                            self._queue.put(rgb, timeout=0.1)
                            break
                        except queue.Full:
                            continue
            self._error = f"{self.kind} {self.spec} stopped delivering frames (end of stream)"
        except Exception as e:  # a driver error ends the stream; the consumer reports it
            self._error = f"{self.kind} {self.spec}: {e}"
        finally:
            if self.live:
                with self._lock:
                    self._lock.notify_all()
            else:
                # The end marker waits for room like a frame: dropped, the consumer would report "no
                # frame for N s" instead of the end of the stream (a slow loop, e.g. settle_s, fills it).
                while not self._stop.is_set():
                    try:
                        self._queue.put(_END, timeout=0.1)
                        break
                    except queue.Full:
                        continue

    def _to_rgb(self, img: np.ndarray) -> np.ndarray:
        """OpenCV's BGR (or BGRA: alpha dropped, said once) as RGB; other layouts pass unchanged, for the
        model's frame check to refuse by name."""
        import cv2

        if img.ndim == 3 and img.shape[2] == 3:
            return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
        if img.ndim == 3 and img.shape[2] == 4:
            if not self._warned_alpha:
                self._warned_alpha = True
                print(f"gmn-edge: warning: {self.kind} {self.spec} delivers frames with an alpha channel; "
                      "it is dropped", file=sys.stderr, flush=True)
            return cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
        return img

    # -- consumer side ---------------------------------------------------------------------------
    def open(self) -> "FrameSource":
        self._thread = threading.Thread(target=self._run, name=f"gmn-edge-camera-{self.kind}", daemon=True)
        self._thread.start()
        return self

    def read(self, timeout: float, newer_than: Optional[float] = None) -> np.ndarray:
        """The next RGB frame; CameraFault after ``timeout`` s without one or when the stream ended."""
        deadline = time.monotonic() + timeout
        if self.live:
            with self._lock:
                while True:
                    if self._latest is not None and (newer_than is None or self._latest[0] > newer_than):
                        self.frames_delivered += 1
                        return self._latest[1]
                    if self._error is not None and not self._thread.is_alive():
                        raise CameraFault(f"{self._error} after {self.frames_delivered} frames")
                    left = deadline - time.monotonic()
                    if left <= 0:
                        raise CameraFault(f"{self.kind} {self.spec}: no frame for {timeout:.1f} s "
                                          f"after {self.frames_delivered} frames")
                    self._lock.wait(left)
        try:
            item = self._queue.get(timeout=timeout)
        except queue.Empty:
            raise CameraFault(f"{self.kind} {self.spec}: no frame for {timeout:.1f} s "
                              f"after {self.frames_delivered} frames") from None
        if item is _END:
            self._queue.put(_END)  # later reads fail the same way
            raise CameraFault(f"{self._error} after {self.frames_delivered} frames")
        self.frames_delivered += 1
        return item

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)  # a blocked driver call is abandoned (daemon thread)


def open_camera(spec: str):
    """``ros2[:topic]`` | ``dds[:topic]`` | a camera index, video file or image folder → a frame
    source (``open()``, ``read(timeout, newer_than)``, ``close()``); ValueError when it cannot be opened."""
    if spec == "ros2" or spec.startswith("ros2:"):
        from gmn_edge.ros2 import Ros2Camera

        return Ros2Camera(spec.partition(":")[2] or None)
    if spec == "dds" or spec.startswith("dds:"):
        try:
            from gmn_edge.dds import DdsCamera  # optional: imports cyclonedds
        except ImportError as e:
            raise ValueError(f"--camera {spec}: {e}") from None
        return DdsCamera(spec.partition(":")[2] or None)
    return FrameSource(spec)

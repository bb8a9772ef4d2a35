"""Row-real's camera views: where the uncalibrated camera stands, how training varies it, and
the unseen place's one fixed pose outside those ranges (paper App. B.2: "we randomize the
background, camera viewpoint, ...").

* ``front`` (the world as it was): at the row's front and side, looking along the row from
  y = -0.42 m. A move along the row is partly a move in depth there, and the varied camera
  hides whether the gripper, 15 cm above the objects, is over an object or one move beside it
  (``benchmarks/offset_probe.py``, docs/row-real.md).
* ``side``: in front of the row, opposite the robot, looking down across it, so that the row
  runs across the image and a move along it is a move across the image; a narrower field of
  view, so that the workspace fills the image.
* ``high``: the same side, higher and steeper (the gripper's height shows less); the arm's
  wrist hides more of the row from there.

Every view keeps the paper's randomisation: the eye within ``EYE_JITTER``, the target within
``TARGET_JITTER``, the field of view within the view's range; its unseen pose lies outside all
three.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from difvar.envs.base import Camera

EYE_JITTER = np.array([0.04, 0.04, 0.03])  # m, per axis, around the view's eye
TARGET_JITTER = np.array([0.03, 0.03, 0.0])  # m, per axis, around the view's target


@dataclass(frozen=True)
class CameraView:
    """One camera placement: the training range's centre and the unseen place's fixed pose.

    Positions in metres (robot base at the origin, table top at z = 0), fields of view in
    degrees (vertical)."""

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    fov_range: tuple[float, float]
    unseen_eye: tuple[float, float, float]
    unseen_target: tuple[float, float, float]
    unseen_fov: float

    def centre(self) -> Camera:
        """The middle of the training range (a fixed camera for probes and tests)."""
        return Camera(eye=self.eye, target=self.target, fov=float(np.mean(self.fov_range)))

    def unseen(self) -> Camera:
        """The unseen place's camera."""
        return Camera(eye=self.unseen_eye, target=self.unseen_target, fov=self.unseen_fov)

    def sample(self, rng: np.random.Generator) -> Camera:
        """A training camera: eye, target and field of view drawn uniformly in their ranges."""
        eye = np.asarray(self.eye) + rng.uniform(-EYE_JITTER, EYE_JITTER)
        target = np.asarray(self.target) + rng.uniform(-TARGET_JITTER, TARGET_JITTER)
        return Camera(
            eye=tuple(float(v) for v in eye),
            target=tuple(float(v) for v in target),
            fov=float(rng.uniform(*self.fov_range)),
        )


CAMERA_VIEWS: dict[str, CameraView] = {
    "front": CameraView(
        eye=(0.95, -0.42, 0.78),
        target=(0.55, 0.0, 0.0),
        fov_range=(47.0, 53.0),
        unseen_eye=(1.10, -0.18, 0.80),
        unseen_target=(0.56, 0.0, 0.0),
        unseen_fov=56.0,
    ),
    "side": CameraView(
        eye=(1.12, 0.0, 0.80),
        target=(0.56, 0.0, 0.06),
        fov_range=(49.0, 55.0),
        unseen_eye=(1.21, 0.12, 0.86),
        unseen_target=(0.57, 0.04, 0.06),
        unseen_fov=58.0,
    ),
    "high": CameraView(
        eye=(0.92, 0.0, 1.02),
        target=(0.56, 0.0, 0.06),
        fov_range=(47.0, 53.0),
        unseen_eye=(1.01, 0.12, 1.08),
        unseen_target=(0.57, 0.04, 0.06),
        unseen_fov=56.0,
    ),
}
DEFAULT_CAMERA_VIEW = "front"


def named_view(name: str) -> CameraView:
    """The view called ``name``; a ValueError naming the choices otherwise."""
    if name not in CAMERA_VIEWS:
        raise ValueError(f"camera_view {name!r}: choose from {', '.join(CAMERA_VIEWS)}")
    return CAMERA_VIEWS[name]

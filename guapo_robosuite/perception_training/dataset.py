"""The renders of a :func:`~guapo_robosuite.perception_training.learned.train_perception` run, in chunk files.

A run's renders are :func:`generate_dataset`'s (the same random
stream: one scene seeded by the generator's first draw, then one ``scene.sample(rng)`` per image), cropped to the
input window and written as they come in chunks of at most :data:`RENDER_CHUNK_IMAGES` images,
``<out>.partial/renders_{train,val}_NNNNN.npz`` (``np.savez``, read with ``allow_pickle=False``): ``images`` uint8
(n, h, w, 3), ``keypoints_px`` (n, 9, 2) full-image pixels, ``visible`` (n, 9), ``start``, the scene seed, the
numpy generator state after the chunk, the run's config hash and the render seconds. A resumed run loads the
chunks on disk and renders on from the saved generator state, so the data do not depend on interruptions.
"""

from __future__ import annotations

import io
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.errors import ConfigError, DataFileError
from guapo_robosuite.io.atomic import atomic_write_bytes
from guapo_robosuite.perception.cuboid import NUM_KEYPOINTS

if TYPE_CHECKING:
    from guapo_robosuite.perception_training.synthetic import RandomizationConfig

FloatArray = NDArray[np.float64]

@dataclass(frozen=True)
class SyntheticDataset:
    """A batch of randomised renders (see :func:`generate_dataset`).

    Attributes:
        images: uint8 (N, h, w, 3): full frames, or the ``roi_px`` crop of each frame.
        keypoints_px: (N, 9, 2) keypoints in *full-image* pixels (subtract ``roi_px[:2]`` for crop pixels).
        visible: (N, 9) bool.
        roi_px: ``(x0, y0, w, h)`` of the crop in full-image pixels, or None for full frames.
        image_size_px: ``(W, H)`` of the full frames.
    """

    images: NDArray[np.uint8]
    keypoints_px: FloatArray
    visible: NDArray[np.bool_]
    roi_px: tuple[int, int, int, int] | None
    image_size_px: tuple[int, int]

    def __len__(self) -> int:
        return int(self.images.shape[0])



def generate_dataset(
    n_images: int,
    seed: int | np.random.Generator,
    roi_px: tuple[int, int, int, int] | None = None,
    randomization: RandomizationConfig | None = None,
    task_config: PegInHoleConfig | None = None,
    progress: bool = False,
    desc: str = "rendering",
) -> SyntheticDataset:
    """Render ``n_images`` randomised workspace frames with ground-truth keypoints.

    Args:
        n_images: number of images, >= 1.
        seed: seeds everything random (an int, or a generator to draw from).
        roi_px: ``(x0, y0, w, h)`` crop in full-image pixels to keep (saves memory), or None for full frames.
        randomization: randomisation ranges; defaults to :class:`RandomizationConfig`.
        task_config: the PegInHole task settings (camera, box size, placement ranges); default
            :class:`PegInHoleConfig` with the wrist camera off.
        progress: show a tqdm progress bar.
        desc: the progress bar's label.

    Returns:
        A :class:`SyntheticDataset`; keypoints in full-image pixels.
    """
    if isinstance(n_images, bool) or not isinstance(n_images, int) or n_images < 1:
        raise ConfigError(f"n_images must be an integer >= 1, got {n_images!r}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    cfg = (task_config if task_config is not None else PegInHoleConfig()).replace(use_wrist_camera=False)
    W, H = cfg.global_camera_width_px, cfg.global_camera_height_px
    if roi_px is not None:
        x0, y0, w, h = roi_px
        if not (0 <= x0 and 0 <= y0 and w >= 1 and h >= 1 and x0 + w <= W and y0 + h <= H):
            raise ConfigError(f"roi_px {roi_px} must lie inside the {W}x{H} image")
        shape = (n_images, h, w, 3)
    else:
        shape = (n_images, H, W, 3)
    images = np.zeros(shape, dtype=np.uint8)
    keypoints = np.zeros((n_images, NUM_KEYPOINTS, 2))
    visible = np.zeros((n_images, NUM_KEYPOINTS), dtype=bool)
    from guapo_robosuite.perception_training.synthetic import PerceptionScene

    scene = PerceptionScene(robots="Panda", task_config=cfg, seed=int(rng.integers(2**31)),
                            randomization=randomization)
    try:
        scene.reset()
        iterator: Any = range(n_images)
        if progress:
            from tqdm import tqdm

            iterator = tqdm(iterator, desc=desc, unit="img", dynamic_ncols=True)
        for i in iterator:
            s = scene.sample(rng)
            img = s.image if roi_px is None else s.image[roi_px[1]:roi_px[1] + roi_px[3], roi_px[0]:roi_px[0] + roi_px[2]]
            images[i] = img
            keypoints[i] = s.keypoints_px
            visible[i] = s.visible
    finally:
        scene.close_renderers()
        scene.close()
    return SyntheticDataset(images, keypoints, visible, roi_px, (W, H))


#: Renders per chunk file ``<out>.partial/renders_{train,val}_NNNNN.npz``: a kill while rendering loses at most this
#: many images (at the default 128x112-pixel window a chunk is ~10.8 MB and ~25 s of rendering on one core; the
#: default 3000 training renders take ~130 MB in 12 chunks).
RENDER_CHUNK_IMAGES = 250


def chunk_path(partial: Path, kind: str, index: int) -> Path:
    return partial / f"renders_{kind}_{index:05d}.npz"


def save_chunk(path: Path, images: NDArray[np.uint8], keypoints: FloatArray, visible: NDArray[np.bool_], start: int,
                scene_seed: int, rng: np.random.Generator, digest: str, render_s: float) -> None:
    """One chunk of renders and the generator state after it (``np.savez`` to memory, then an atomic write)."""
    buffer = io.BytesIO()
    np.savez(buffer, images=images, keypoints_px=keypoints, visible=visible, start=np.int64(start),
             scene_seed=np.int64(scene_seed), rng_state=np.array(json.dumps(rng.bit_generator.state)),
             config_sha256=np.array(digest), render_s=np.float64(render_s))
    atomic_write_bytes(path, buffer.getvalue())


def load_chunk(path: Path, digest: str, hw: tuple[int, int]) -> dict[str, Any]:
    """A chunk written by :func:`save_chunk` (``allow_pickle=False``), checked; DataFileError names the file."""
    keys = ("images", "keypoints_px", "visible", "start", "scene_seed", "rng_state", "config_sha256", "render_s")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in keys if k not in z.files]
            if missing:
                raise DataFileError(f"partial render file {str(path)!r} lacks {missing}")
            c = {k: z[k] for k in keys}
        rng_state = json.loads(str(c["rng_state"]))
    except DataFileError:
        raise
    except Exception as exc:  # zipfile / numpy / json raise many types for corrupt or truncated files
        raise DataFileError(f"partial render file {str(path)!r} is corrupt or unreadable: {exc}") from exc
    if str(c["config_sha256"]) != digest:
        raise DataFileError(f"partial render file {str(path)!r} was rendered for a different config")
    n = c["images"].shape[0] if c["images"].ndim == 4 else -1
    if (c["images"].dtype != np.uint8 or c["images"].shape[1:] != (*hw, 3) or n < 1
            or c["keypoints_px"].shape != (n, NUM_KEYPOINTS, 2) or c["visible"].shape != (n, NUM_KEYPOINTS)
            or c["visible"].dtype != np.bool_ or not isinstance(rng_state, dict)):
        raise DataFileError(f"partial render file {str(path)!r} has arrays of the wrong shape or type")
    c["rng_state"] = rng_state
    return c


def render_set(kind: str, n: int, seed_seq: list[int], partial: Path, digest: str, roi: tuple[int, int, int, int],
                randomization: Any, task: PegInHoleConfig, progress: bool) -> tuple[Any, int, float]:
    """``generate_dataset(n, default_rng(seed_seq), roi, ...)``, rendered in chunks saved under ``partial``.

    The same random stream as :func:`generate_dataset` (one scene
    seeded by the generator's first draw, then one ``scene.sample(rng)`` per image), so the data do not depend on
    chunking or interruptions. Chunks already on disk are loaded; rendering goes on from the generator state saved
    with the last one, in a new scene with the saved scene seed (``PerceptionScene.randomize`` redraws the whole
    scene from the generator, so a new scene renders the same images).

    Returns:
        ``(SyntheticDataset, chunks reused, render seconds of all chunks)``.
    """
    from tqdm import tqdm

    from guapo_robosuite.perception_training.synthetic import PerceptionScene

    x0, y0, w, h = roi
    images = np.zeros((n, h, w, 3), dtype=np.uint8)
    keypoints = np.zeros((n, NUM_KEYPOINTS, 2))
    visible = np.zeros((n, NUM_KEYPOINTS), dtype=bool)
    rng = np.random.default_rng(seed_seq)
    done, index, render_s = 0, 0, 0.0
    scene_seed: int | None = None
    while (path := chunk_path(partial, kind, index)).exists():
        c = load_chunk(path, digest, (h, w))
        m = int(c["images"].shape[0])
        if int(c["start"]) != done or done + m > n:
            raise DataFileError(f"partial render file {str(path)!r} holds images {int(c['start'])}..."
                                f"{int(c['start']) + m - 1}; expected a chunk starting at {done} of {n} images")
        images[done:done + m], keypoints[done:done + m], visible[done:done + m] = (
            c["images"], c["keypoints_px"], c["visible"])
        try:
            rng.bit_generator.state = c["rng_state"]
        except (TypeError, ValueError, KeyError) as exc:
            raise DataFileError(f"partial render file {str(path)!r} has an invalid generator state: {exc}") from exc
        scene_seed, render_s = int(c["scene_seed"]), render_s + float(c["render_s"])
        done, index = done + m, index + 1
    reused = index
    if done < n:
        t0 = time.time()
        if scene_seed is None:
            scene_seed = int(rng.integers(2**31))  # the first draw, as generate_dataset
        scene = PerceptionScene(robots="Panda", task_config=task, seed=scene_seed, randomization=randomization)
        bar = tqdm(total=n, initial=done, desc=f"rendering {kind}", unit="img", disable=not progress,
                   dynamic_ncols=True)
        try:
            scene.reset()
            while done < n:
                m = min(RENDER_CHUNK_IMAGES, n - done)
                for i in range(done, done + m):
                    s = scene.sample(rng)
                    images[i] = s.image[y0:y0 + h, x0:x0 + w]
                    keypoints[i] = s.keypoints_px
                    visible[i] = s.visible
                    bar.update(1)
                dt = time.time() - t0
                save_chunk(chunk_path(partial, kind, index), images[done:done + m], keypoints[done:done + m],
                            visible[done:done + m], done, scene_seed, rng, digest, dt)
                t0, render_s, done, index = time.time(), render_s + dt, done + m, index + 1
        finally:
            bar.close()
            scene.close_renderers()
            scene.close()
    image_size = (task.global_camera_width_px, task.global_camera_height_px)
    return SyntheticDataset(images, keypoints, visible, roi, image_size), reused, render_s


__all__ = [
    "RENDER_CHUNK_IMAGES", "SyntheticDataset", "chunk_path", "generate_dataset", "load_chunk", "render_set", "save_chunk",
]

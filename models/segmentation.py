"""k-means segmentation of a chart image into water, coast and uncertain zones.

The paper (§2.2) finds "the water covered eligible sections of the map ... using an
efficient k-means clustering method, in which the blue sections of the map is
recognized as the water and the rest are categorized as coastal or uncertain zones
according to its color range", with three classes (§3, Fig. 7(d)). This module
clusters the pixel colours with :class:`sklearn.cluster.KMeans` and names the clusters:

- **water**: the cluster whose centre is the most blue, i.e. has the largest
  ``b − max(r, g)`` (blue above both other channels; grey, sand and green score ≤ 0);
- **coast**: of the other clusters, the one whose centre is farthest (Euclidean RGB
  distance) from the water centre — the colour most unlike sea;
- **uncertain**: every remaining cluster, whose colour lies between the two.
"""

from __future__ import annotations

import os
import re
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from PIL import Image, UnidentifiedImageError

from riimpii.errors import DataError, ProblemError
from riimpii.io import check_input_file
from riimpii.validation import integer

WATER = 0
COAST = 1
UNCERTAIN = 2
CLASS_NAMES = ("water", "coast", "uncertain")

MAX_FIT_PIXELS = 100_000
"""Larger images are fitted on this many randomly drawn pixels (then every pixel is
labelled with its nearest centre)."""

MAX_IMAGE_PIXELS = 40_000_000
"""Largest chart or mask image, pixels (e.g. 8000 × 5000): its float RGB copy takes
0.96 GB. Pillow's own guard against decompression bombs lies above it."""

N_INIT = 4
"""k-means restarts (fixed, so the result depends only on ``random_state``)."""


@dataclass(frozen=True, eq=False)
class ChartSegmentation:
    """The classes of a chart image's pixels.

    Attributes
    ----------
    labels : ndarray (h, w) of int8
        :data:`WATER`, :data:`COAST` or :data:`UNCERTAIN` per pixel; row 0 is the top
        (north) of the image, as read.
    centers : ndarray (n_clusters, 3)
        k-means cluster centres, RGB in [0, 1].
    cluster_class : ndarray (n_clusters,)
        The class given to each cluster.
    """

    labels: np.ndarray
    centers: np.ndarray
    cluster_class: np.ndarray

    @property
    def water_mask(self) -> np.ndarray:
        """Pixels classed as water (eligible for deployment)."""
        return self.labels == WATER

    @property
    def forbidden_mask(self) -> np.ndarray:
        """Pixels classed as coast or uncertain (forbidden, the paper's {Map = 0})."""
        return self.labels != WATER


def read_image(image: Any, field: str = "chart", what: str = "image") -> np.ndarray:
    """Return ``image`` (a path or an (h, w, 3|4) array) as (h, w, 3) RGB floats in [0, 1].

    Paths are read with Pillow (PNG, JPEG, ...); uint8 arrays are scaled by 1/255, float
    arrays must already lie in [0, 1]; an alpha channel is dropped. Anything else, or
    an image of more than ``MAX_IMAGE_PIXELS`` (checked from a file's header, before
    it is decoded), raises :class:`~riimpii.errors.DataError` naming ``field``.
    """
    if isinstance(image, (str, os.PathLike)):
        shown = os.fspath(image)
        check_input_file(image, f"{field}: cannot read {what} '{shown}'")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                opened = Image.open(image)
            with opened:
                _check_pixels(opened.height, opened.width, field, f"{what} '{shown}'")
                return np.asarray(opened.convert("RGB"), dtype=float) / 255.0
        except DataError:  # too many pixels
            raise
        except Image.DecompressionBombError as exc:  # beyond Pillow's guard, even further beyond ours
            count = re.search(r"\((\d+) pixels\)", str(exc))
            size = f"{int(count.group(1))} pixels" if count else "too many pixels"
            raise DataError(f"{field}: {what} '{shown}' has {size}, more than the "
                            f"{MAX_IMAGE_PIXELS} allowed") from None
        except (OSError, UnidentifiedImageError, ValueError) as exc:
            reason = exception_reason(exc)
            raise DataError(f"{field}: cannot read {what} '{shown}': {reason}") from None
    array = np.asarray(image)
    if array.ndim != 3 or array.shape[2] not in (3, 4) or 0 in array.shape:
        raise DataError(
            f"{field}: expected an (h, w, 3) or (h, w, 4) image, got shape {array.shape}"
        )
    _check_pixels(array.shape[0], array.shape[1], field, what)
    rgb = array[..., :3]
    if rgb.dtype == np.uint8:
        return rgb / 255.0
    if rgb.dtype.kind != "f" or not np.all((rgb >= 0) & (rgb <= 1)):
        raise DataError(f"{field}: expected uint8 or float colours in [0, 1], got {rgb.dtype}")
    return rgb.astype(float)


def segment_chart(
    image: Any, n_clusters: int = 3, random_state: int = 0
) -> ChartSegmentation:
    """Segment a chart image into water / coast / uncertain by k-means on pixel colours.

    Parameters
    ----------
    image : path or ndarray (h, w, 3|4)
        The chart; see :func:`read_image`.
    n_clusters : int
        Number of colour clusters (the paper uses 3). With more than 3, every cluster
        that is neither water nor coast is uncertain; with 2 there is no uncertain zone.
    random_state : int
        Seed of the k-means initialisation and of the pixel subsample.

    Returns
    -------
    ChartSegmentation

    Notes
    -----
    Colours are quantised to 8 bits per channel and k-means runs on the distinct colours
    weighted by their pixel counts, which minimises the same objective as clustering
    every pixel but costs far less on charts, which hold few colours.
    """
    n_clusters = integer(n_clusters, "n_clusters")
    if n_clusters < 2:
        raise ProblemError(f"n_clusters: must be >= 2, got {n_clusters}")
    rgb = read_image(image)
    codes = _colour_codes(rgb)
    colours, inverse = np.unique(codes, return_inverse=True)
    rng = np.random.default_rng(random_state)
    fit_codes = codes if codes.size <= MAX_FIT_PIXELS else rng.choice(codes, MAX_FIT_PIXELS)
    fit_colours, counts = np.unique(fit_codes, return_counts=True)
    if fit_colours.size < n_clusters:
        raise DataError(
            f"chart: the image has {fit_colours.size} distinct colours, "
            f"fewer than n_clusters={n_clusters}"
        )
    from sklearn.cluster import KMeans  # imported here: scikit-learn takes a second to import

    kmeans = KMeans(n_clusters=n_clusters, n_init=N_INIT, random_state=random_state)
    kmeans.fit(_decode(fit_colours), sample_weight=counts)
    cluster_class = classify_clusters(kmeans.cluster_centers_)
    labels = cluster_class[kmeans.predict(_decode(colours))][inverse.ravel()]
    return ChartSegmentation(
        labels=labels.reshape(rgb.shape[:2]),
        centers=kmeans.cluster_centers_,
        cluster_class=cluster_class,
    )


def classify_clusters(centers: np.ndarray) -> np.ndarray:
    """Class of each RGB cluster centre by the rule in the module docstring."""
    blueness = centers[:, 2] - np.maximum(centers[:, 0], centers[:, 1])
    water = int(np.argmax(blueness))
    distance = np.linalg.norm(centers - centers[water], axis=1)
    distance[water] = -np.inf
    classes = np.full(len(centers), UNCERTAIN, dtype=np.int8)
    classes[water] = WATER
    classes[int(np.argmax(distance))] = COAST
    return classes


def _check_pixels(height: int, width: int, field: str, what: str) -> None:
    if height * width > MAX_IMAGE_PIXELS:
        raise DataError(f"{field}: {what} has {height * width} pixels ({width} × {height}), more "
                        f"than the {MAX_IMAGE_PIXELS} allowed")


def exception_reason(exc: BaseException) -> str:
    """The first line of an exception's message (its class name if empty), for one-line errors."""
    lines = str(exc).splitlines()
    return lines[0] if lines else type(exc).__name__


def _colour_codes(rgb: np.ndarray) -> np.ndarray:
    """Pack (h, w, 3) colours in [0, 1] into one int per pixel (8 bits a channel)."""
    channels = np.rint(rgb.reshape(-1, 3) * 255).astype(np.int32)
    return (channels[:, 0] << 16) | (channels[:, 1] << 8) | channels[:, 2]


def _decode(codes: np.ndarray) -> np.ndarray:
    """Inverse of :func:`_colour_codes`: (n, 3) RGB in [0, 1]."""
    return np.column_stack([(codes >> 16) & 255, (codes >> 8) & 255, codes & 255]) / 255.0

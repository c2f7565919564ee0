"""Component batches built straight in Arrow, for the hot paths of the loggers.

rerun-sdk converts archetype arguments (NumPy arrays, lists) to Arrow on every call, about
30 us per ``rr.log`` of a Transform3D or Scalars on the test machine; building the Arrow array
here and handing it to ``rr.log`` / ``send_columns`` under the archetype's own component
descriptor skips that (``bench/bench_rerun_sink.py``). The Arrow types are rerun-sdk's:
``fixed_size_list<float32 not null>[k]`` for positions and vectors (k=3) and quaternions (k=4,
x y z w), ``list<that, not null>`` for line strips, ``fixed_size_list<float64>[2]`` for
latitude/longitude and lists of those for geographic line strings, ``uint32`` RGBA for colours,
``utf8`` for text and ``float64`` for scalars. Reading the recordings back in the tests checks them.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import rerun as rr
from numpy.typing import ArrayLike

_F32_LIST = {k: pa.list_(pa.field("item", pa.float32(), nullable=False), k) for k in (3, 4)}
_STRIP = pa.list_(pa.field("item", _F32_LIST[3], nullable=False))
_LAT_LON = pa.list_(pa.field("item", pa.float64(), nullable=False), 2)
_GEO_STRIP = pa.list_(pa.field("item", _LAT_LON, nullable=False))
TRANSLATION = rr.Transform3D.descriptor_translation()
QUATERNION = rr.Transform3D.descriptor_quaternion()
SCALARS = rr.Scalars.descriptor_scalars()


class ArrowBatch:
    """A prebuilt Arrow array as a rerun-sdk component batch (``as_arrow_array``)."""

    __slots__ = ("_array",)

    def __init__(self, array: pa.Array) -> None:
        self._array = array

    def as_arrow_array(self) -> pa.Array:
        return self._array


def fixed_list_array(values: ArrayLike, k: int) -> pa.FixedSizeListArray:
    """``(N, k)`` or ``(k,)`` values as N float32 lists of length ``k`` (k = 3 or 4)."""
    flat = pa.array(np.ascontiguousarray(values, dtype=np.float32).reshape(-1))
    return pa.FixedSizeListArray.from_arrays(flat, type=_F32_LIST[k])


def batch(descriptor: rr.ComponentDescriptor, array: pa.Array) -> rr.DescribedComponentBatch:
    """``array`` as the component ``descriptor`` (one of an archetype's ``descriptor_*()``)."""
    return rr.DescribedComponentBatch(ArrowBatch(array), descriptor)


def colors_array(rgb: ArrayLike) -> pa.Array:
    """``(k, 3)`` uint8 RGB as Rerun's packed ``0xRRGGBBAA`` colours (opaque)."""
    c = np.asarray(rgb, dtype=np.uint32).reshape(-1, 3)
    return pa.array((c[:, 0] << 24) | (c[:, 1] << 16) | (c[:, 2] << 8) | np.uint32(0xFF))


def strips_array(strips: np.ndarray) -> pa.Array:
    """``(k, m, 3)`` points as k line strips of m points each [scene units] (k may be 0)."""
    k, m = strips.shape[0], strips.shape[1]
    offsets = pa.array(np.arange(k + 1, dtype=np.int32) * m)
    return pa.ListArray.from_arrays(
        offsets, fixed_list_array(strips.reshape(-1, 3), 3), type=_STRIP
    )


def lat_lon_array(lat_lon_deg: np.ndarray) -> pa.FixedSizeListArray:
    """``(k, 2)`` (latitude, longitude) [deg] as Rerun's float64 ``LatLon`` pairs."""
    flat = pa.array(np.ascontiguousarray(lat_lon_deg, dtype=np.float64).reshape(-1))
    return pa.FixedSizeListArray.from_arrays(flat, type=_LAT_LON)


def geo_strips_array(strips: np.ndarray) -> pa.Array:
    """``(k, m, 2)`` (lat, lon) [deg] as k geographic line strings of m points (k may be 0)."""
    k, m = strips.shape[0], strips.shape[1]
    offsets = pa.array(np.arange(k + 1, dtype=np.int32) * m)
    return pa.ListArray.from_arrays(offsets, lat_lon_array(strips.reshape(-1, 2)), type=_GEO_STRIP)


def text_array(texts: list[str]) -> pa.Array:
    """Strings as Rerun text."""
    return pa.array(texts, type=pa.string())


def scalars_batch(values: ArrayLike) -> list[rr.DescribedComponentBatch]:
    """One row of ``Scalars:scalars`` (one value per series), for ``rr.log``."""
    array = pa.array(np.asarray(values, dtype=np.float64).reshape(-1))
    return [rr.DescribedComponentBatch(ArrowBatch(array), SCALARS)]

"""Names for the numpy array types usdprobe passes around (type hints only, no behaviour).

Each says the dtype the code makes or keeps, so a hint reads as what the array holds:
positions, bounds and computed weights are float64 (`FloatArray`); what a bake stores is
float32 (`Float32Array`: binding primvars, weights textures) or float16 (`Float16Array`:
the EXR texels); points as stored stay float32 or float64 until they are transformed
(`FloatingArray`); USD's int arrays are int32 (`Int32Array`), indices numpy makes are int64
(`IntArray`), and indices that may be either are `IndexArray`; texture mode keeps a UV
pair as one complex number (`ComplexArray`). `Array` is for the arrays
whose dtype truly varies (or that are taken as whatever the caller has).
"""

from __future__ import annotations

from typing import Any, TypeAlias

import numpy as np
import numpy.typing as npt

FloatArray: TypeAlias = npt.NDArray[np.float64]
Float32Array: TypeAlias = npt.NDArray[np.float32]
Float16Array: TypeAlias = npt.NDArray[np.float16]
FloatingArray: TypeAlias = npt.NDArray[np.floating[Any]]  # float32 or float64, as stored
IntArray: TypeAlias = npt.NDArray[np.int64]
Int32Array: TypeAlias = npt.NDArray[np.int32]
IndexArray: TypeAlias = npt.NDArray[np.signedinteger[Any]]  # int32 or int64 (or intp)
BoolArray: TypeAlias = npt.NDArray[np.bool_]
ComplexArray: TypeAlias = npt.NDArray[np.complexfloating[Any, Any]]  # complex64 or complex128
Array: TypeAlias = npt.NDArray[Any]  # the dtype varies


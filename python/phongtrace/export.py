"""The exports of a :class:`~phongtrace.Frame` to other tools, under their former module name.

They live with ``Frame`` in ``frame.py``; this module keeps ``phongtrace.export`` imports working.
"""

from .frame import arrays, png_bytes, save_exr, save_npy, save_npz, to_pil

__all__ = ["arrays", "png_bytes", "save_exr", "save_npy", "save_npz", "to_pil"]

"""Camera "nlos" captures (docs/nlos.md): y-tal's capture files and their
reconstruction.

y-tal 0.20 imports nptyping 2.5, which reads numpy aliases that numpy 2
removed (np.bool8, np.object0, ...); ``import_tal`` puts them back (as the
types they named) before importing ``tal``, so y-tal runs on the numpy the
rest of toftracer's tools use.
"""
from __future__ import annotations

import numpy as np

# numpy 1.x aliases removed in numpy 2, as nptyping 2.5 reads them.
_NUMPY1_ALIASES = {
    "bool8": "bool_", "object0": "object_", "int0": "intp", "uint0": "uintp", "float_": "float64",
    "longfloat": "longdouble", "singlecomplex": "complex64", "complex_": "complex128", "cfloat": "complex128",
    "clongfloat": "clongdouble", "longcomplex": "clongdouble", "void0": "void", "bytes0": "bytes_",
    "str0": "str_", "string_": "bytes_", "unicode_": "str_",
}


def import_tal():
    """Returns the ``tal`` module (y-tal), with tal.io and tal.reconstruct loaded."""
    for old, new in _NUMPY1_ALIASES.items():
        if old not in np.__dict__ and not hasattr(np, old):
            try:
                setattr(np, old, getattr(np, new))
            except AttributeError:
                pass
    import tal  # noqa: F401
    import tal.io  # noqa: F401
    import tal.reconstruct  # noqa: F401
    tal.set_log_level(tal.LogLevel.WARNING) if hasattr(tal, "set_log_level") else None
    return tal


def reconstruct(path: str, depths=None, resolution: float | None = None, wavelength: float | None = None):
    """Filtered backprojection (y-tal's phasor-field filter + backprojection,
    tal.reconstruct.fbp) of the capture at ``path`` over a volume above the
    scan grid: (volume_xyz (X, Y, Z, 3), |reconstruction| (X, Y, Z)).

    depths: the depths (m, along the wall's normal, away from it) to
    reconstruct; by default 0.05 m to the longest path's half, in steps of the
    grid spacing. wavelength: the phasor field's wavelength (m), by default 4
    grid spacings.
    """
    tal = import_tal()
    data = tal.io.read_capture(path)
    grid = np.asarray(data.sensor_grid_xyz, dtype=np.float64)
    normal = np.asarray(data.sensor_grid_normals, dtype=np.float64).reshape(-1, 3).mean(axis=0)
    normal /= np.linalg.norm(normal)
    sx, sy, _ = grid.shape
    spacing = max(np.linalg.norm(grid[min(1, sx - 1), 0] - grid[0, 0]),
                  np.linalg.norm(grid[0, min(1, sy - 1)] - grid[0, 0]))
    if resolution is None:
        resolution = spacing
    if depths is None:
        t_end = float(data.t_start) + float(data.delta_t) * data.H.shape[0]
        depths = np.arange(0.05, 0.5 * t_end, resolution)
    depths = np.asarray(depths, dtype=np.float64)
    volume = grid[:, :, None, :] + depths[None, None, :, None] * normal[None, None, None, :]
    if wavelength is None:
        wavelength = 4.0 * spacing
    rec = tal.reconstruct.fbp.solve(data, wl_mean=wavelength, wl_sigma=wavelength / np.sqrt(2.0),
                                    volume_xyz=volume, volume_format=tal.enums.VolumeFormat.X_Y_Z_3,
                                    camera_system=tal.enums.CameraSystem.DIRECT_LIGHT, progress=False)
    return volume, np.abs(rec)

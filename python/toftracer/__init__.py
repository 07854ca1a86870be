"""toftracer's Python side: readers for every output (text, NPY, HDF5,
EXR) returning numpy arrays with bin edges and metadata, CW-ToF
post-processing (``toftracer.cwtof``) and plots (``toftracer.plotting``,
needs matplotlib). Install with ``pip install -e python/``.

    import toftracer
    h = toftracer.read("corner.h5")          # FilmData: .data [y, x, bin], .bin_edges, .meta
    d, L = toftracer.read_histograms("corner.txt")[(50, 50)]
    f = toftracer.render("scene.pbrt", spp=64, seed=1)   # runs the binary, returns the same FilmData
"""
from .textio import (SPEED_OF_LIGHT, TemplateParams, TofDataError, coords_text, format_number,  # noqa: F401
                     parse_histograms, parse_template_header, read_groundtruth, read_histograms,
                     read_signal, read_template_params)
from .readers import FilmData, read, read_exr, read_hdf5, read_npy, read_text  # noqa: F401
from .render import RenderError, render  # noqa: F401
from . import cwtof  # noqa: F401

__version__ = "0.1.0"

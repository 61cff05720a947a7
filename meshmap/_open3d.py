"""Import Open3D on headless Linux, where ``libusb-1.0.so.0`` is often missing.

Open3D's wheels link against libusb for RealSense support. The ``libusb-package`` wheel ships
the library; loading it with ``RTLD_GLOBAL`` before ``import open3d`` lets the dynamic linker
resolve Open3D's dependency, so a plain ``pip install`` is enough.
"""

from __future__ import annotations

import ctypes
import importlib
import sys
from types import ModuleType


def _preload_libusb() -> None:
    if not sys.platform.startswith("linux"):
        return
    try:
        ctypes.CDLL("libusb-1.0.so.0", mode=ctypes.RTLD_GLOBAL)
        return
    except OSError:
        pass
    try:
        import libusb_package
    except ImportError:
        return
    path = libusb_package.get_library_path()
    if path is not None:
        ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)


def open3d() -> ModuleType:
    """Return the ``open3d`` module, preloading libusb first where needed."""
    if "open3d" not in sys.modules:
        _preload_libusb()
    return importlib.import_module("open3d")

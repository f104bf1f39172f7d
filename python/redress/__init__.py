"""redress: dress a garment fitted on a body at rest onto the same body in any pose.

Fast (milliseconds), penetration-free and size-keeping; after Zhong (2008).
"""

from .api import Binding, DressResult, MeshLike, as_mesh, bind, drape, dress, position_adjust
from .errors import (
    InvalidMeshError,
    InvalidOptionError,
    MeshFormatError,
    MeshMismatchError,
    RedressError,
)
from .io.mesh import MeshData, read_mesh, write_mesh
from .layers import LayeredBinding, PiecesBinding, bind_layers, bind_pieces

__version__ = "0.1.0"

__all__ = [
    "Binding",
    "DressResult",
    "MeshData",
    "MeshLike",
    "LayeredBinding",
    "PiecesBinding",
    "InvalidMeshError",
    "InvalidOptionError",
    "MeshFormatError",
    "MeshMismatchError",
    "RedressError",
    "as_mesh",
    "bind",
    "bind_layers",
    "bind_pieces",
    "dress",
    "drape",
    "position_adjust",
    "read_mesh",
    "write_mesh",
    "__version__",
]

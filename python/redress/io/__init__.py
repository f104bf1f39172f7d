"""File formats: meshes (OBJ/PLY/...), point caches (PC2, USD), glTF binary, frame sequences.

Every writer is atomic (:mod:`redress.io.atomic`): an error never leaves a partial file.
"""

from .atomic import atomic_dir, atomic_write
from .frames import FrameSequence, FrameSink, natural_key, open_frame_sink, read_frames
from .glb import GlbMesh, vertex_normals, write_glb
from .gltf_skin import read_gltf_animation, read_gltf_skinned_mesh
from .mesh import MeshData, read_mesh, validate_mesh, write_mesh
from .pc2 import Pc2Header, Pc2Writer, read_pc2, read_pc2_header, write_pc2
from .usd import UsdaWriter, read_usd_frames, write_usda

__all__ = [
    "FrameSequence",
    "FrameSink",
    "GlbMesh",
    "MeshData",
    "Pc2Header",
    "Pc2Writer",
    "UsdaWriter",
    "atomic_dir",
    "atomic_write",
    "natural_key",
    "open_frame_sink",
    "read_frames",
    "read_gltf_animation",
    "read_gltf_skinned_mesh",
    "read_mesh",
    "read_pc2",
    "read_pc2_header",
    "read_usd_frames",
    "validate_mesh",
    "vertex_normals",
    "write_glb",
    "write_mesh",
    "write_pc2",
    "write_usda",
]

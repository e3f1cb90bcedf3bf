"""The vision layer: camera sources, ArUco marker poses, the frame chain, the object glossary, the service."""

from .camera import CameraError, CameraSource, Frame, intrinsics_from_fovy
from .frames import chain, invert, make_T, pose_of
from .glossary import Glossary, GlossaryError, ObjectSpec, load_glossary
from .hand_eye import Extrinsics, load_hand_eye
from .markers import Marker, detect_markers
from .objects import ObjectTracker, TrackedObject
from .service import VisionError, VisionService

__all__ = ["CameraError", "CameraSource", "Extrinsics", "Frame", "Glossary", "GlossaryError", "Marker", "ObjectSpec",
           "ObjectTracker", "TrackedObject", "VisionError", "VisionService", "chain", "detect_markers",
           "intrinsics_from_fovy", "invert", "load_glossary", "load_hand_eye", "make_T", "pose_of"]


def __getattr__(name):
    """Camera classes load lazily: MujocoCamera pulls in mujoco, the others their drivers."""
    if name == "MujocoCamera":
        from .mujoco_camera import MujocoCamera
        return MujocoCamera
    if name == "OpenCVCamera":
        from .opencv_camera import OpenCVCamera
        return OpenCVCamera
    if name == "RealSenseCamera":
        from .realsense_camera import RealSenseCamera
        return RealSenseCamera
    raise AttributeError(f"module 'perception' has no attribute {name!r}")

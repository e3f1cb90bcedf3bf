"""The vision layer: camera sources, ArUco marker poses, the frame chain, the object glossary, the service.

Every name loads on first use (PEP 562): `bt-runtime` starts without importing OpenCV, SciPy or a camera
driver (MujocoCamera pulls in mujoco, the others their drivers).
"""

from importlib import import_module

_SOURCES = {"CameraError": "camera", "CameraSource": "camera", "Frame": "camera", "intrinsics_from_fovy": "camera",
            "chain": "frames", "invert": "frames", "make_T": "frames", "pose_of": "frames",
            "Glossary": "glossary", "GlossaryError": "glossary", "ObjectSpec": "glossary",
            "load_glossary": "glossary", "Extrinsics": "hand_eye", "load_hand_eye": "hand_eye",
            "Marker": "markers", "detect_markers": "markers", "ObjectTracker": "tracks",
            "TrackedObject": "objects", "VisionError": "service", "VisionService": "service",
            "MujocoCamera": "mujoco_camera", "OpenCVCamera": "opencv_camera", "RealSenseCamera": "realsense_camera"}

__all__ = sorted(name for name, module in _SOURCES.items() if not module.endswith("_camera"))


def __getattr__(name: str):
    if name not in _SOURCES:
        raise AttributeError(f"module 'perception' has no attribute {name!r}")
    value = getattr(import_module(f".{_SOURCES[name]}", __name__), name)
    globals()[name] = value  # cached: later look-ups skip __getattr__
    return value

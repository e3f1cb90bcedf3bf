"""The contracts a tree runs on: the node registry, the blackboard, clocks and deadlines, the context and its services, poses, parameter checks, backends."""

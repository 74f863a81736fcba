"""The grasp problem: candidates, contact models, the required external force set, the constant per-candidate model."""

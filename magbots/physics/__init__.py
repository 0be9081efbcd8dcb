"""Description -> MjSpec -> MjModel: the chain, its joints, and one module per effect."""

from magbots.physics.builder import build, segment_lengths
from magbots.physics.model import BuiltModel, Segment, Spring

__all__ = ["BuiltModel", "Segment", "Spring", "build", "segment_lengths"]
